//! Block-circulant CARE through the discrete Fourier transform.
//!
//! With $N$ groups of $p$ states and $m_b$ inputs, and block $(i, j)$ of each
//! matrix equal to its generator $M_{(j-i) \bmod N}$, the block DFT
//! $\hat M_k = \sum_d M_d\,\omega^{dk}$, $\omega = e^{2\pi i/N}$, turns products into
//! products and transposes into conjugate transposes, so the CARE splits into
//! $N$ independent complex CAREs of size $p$:
//! $$\hat A_k^\mathsf{H}\hat X_k + \hat X_k\hat A_k - (\hat X_k\hat B_k + \hat S_k)\hat R_k^{-1}(\hat B_k^\mathsf{H}\hat X_k + \hat S_k^\mathsf{H}) + \hat Q_k = 0,$$
//! and $X_d = \frac1N\sum_k \hat X_k\,\omega^{-dk}$ (one FFT per entry). Real data
//! give $\hat X_{N-k} = \overline{\hat X_k}$, so only $k \le N/2$ are solved.
//!
//! Frequencies $0$ and $N/2$ are real problems, solved by the dense solver. The
//! others, for $p \le 2$ and $m_b \le 2$ (an SPA has $p = 2$, $m_b = 1$), are
//! solved by Newton–Kleinman on stack-allocated matrices, started from the
//! solution at the previous frequency (which varies smoothly with $k$); a
//! frequency where that start is not stabilizing, or Newton does not converge,
//! or the result fails its check, is solved instead through its real
//! embedding $M_r + iM_i \mapsto \begin{bmatrix}M_r & -M_i\\\\ M_i & M_r\end{bmatrix}$
//! by the dense solver, as are all frequencies of larger blocks.
//!
//! The residual is checked in the frequency domain: by Parseval the Frobenius
//! norm of a block-circulant matrix is $\big(\sum_k\lVert\hat M_k\rVert_F^2\big)^{1/2}$,
//! so the relative residual of the whole $Nn$-state problem (as on
//! [`super::RiccatiSolution::relative_residual`]) is assembled from the
//! frequencies' pieces, up to the rounding of the FFT.

use super::general;
use super::problem::{CareMethod, Equation, Problem, RiccatiOptions};
use super::residual::{accept_parts, parts_with_floor};
use crate::error::{Error, Result};
use nalgebra::{DMatrix, SMatrix};
use num_complex::Complex64;
use rustfft::FftPlanner;

/// A block generator: `(offset d, block)` is block $(i, (i + d) \bmod N)$ for every i.
pub type Generator = (usize, DMatrix<f64>);

/// A block-circulant Riccati problem given by its generators (only the
/// non-zero offsets need be listed; repeated offsets are added).
#[derive(Debug, Clone, PartialEq)]
pub struct BlockCirculantProblem {
    count: usize,
    p: usize,
    mb: usize,
    a: Vec<Generator>,
    b: Vec<Generator>,
    q: Vec<Generator>,
    r: Vec<Generator>,
    s: Vec<Generator>,
}

/// The stabilizing solution of a block-circulant CARE, by its generators.
#[derive(Debug, Clone)]
pub struct BlockCirculantSolution {
    /// $X_d$ for $d = 0 \dots N-1$ ($p \times p$): block $(i, (i + d) \bmod N)$ of X.
    pub x: Vec<DMatrix<f64>>,
    /// $K_d$ ($m_b \times p$): block $(i, (i + d) \bmod N)$ of the gain.
    pub gain: Vec<DMatrix<f64>>,
    /// All $Np$ eigenvalues of the closed loop $A - BK$.
    pub closed_loop_eigenvalues: Vec<Complex64>,
    /// Relative residual of the whole problem (see the module docs).
    pub relative_residual: f64,
    /// Its rounding floor (as [`super::RiccatiSolution::residual_floor`]),
    /// assembled from the frequencies' floors like the residual.
    pub residual_floor: f64,
}

impl BlockCirculantSolution {
    /// The full $Np \times Np$ matrix X with groups contiguous (group k's states
    /// at $kp \dots kp + p - 1$).
    pub fn x_dense(&self) -> DMatrix<f64> {
        expand(&self.x)
    }

    /// The full gain ($Nm_b \times Np$), groups contiguous.
    pub fn gain_dense(&self) -> DMatrix<f64> {
        expand(&self.gain)
    }
}

fn expand(blocks: &[DMatrix<f64>]) -> DMatrix<f64> {
    let count = blocks.len();
    let (rb, cb) = blocks.first().map_or((0, 0), |b| b.shape());
    DMatrix::from_fn(count * rb, count * cb, |i, j| {
        let (bi, bj) = (i / rb, j / cb);
        blocks[(bj + count - bi) % count][(i % rb, j % cb)]
    })
}

fn merge(
    list: Vec<Generator>,
    count: usize,
    what: &str,
    shape: (usize, usize),
) -> Result<Vec<Generator>> {
    let mut out: Vec<Generator> = Vec::new();
    for (d, m) in list {
        if d >= count {
            return Err(Error::dimension(
                format!("{what} generator offset"),
                format!("below the group count {count}"),
                d,
            ));
        }
        if m.shape() != shape {
            return Err(Error::dimension(
                format!("{what} generator {d}"),
                format!("{}×{}", shape.0, shape.1),
                format!("{}×{}", m.nrows(), m.ncols()),
            ));
        }
        if let Some((i, j)) = (0..m.ncols())
            .flat_map(|j| (0..m.nrows()).map(move |i| (i, j)))
            .find(|&(i, j)| !m[(i, j)].is_finite())
        {
            return Err(Error::NotFinite {
                what: format!("{what} generator {d} [({i}, {j})]"),
                value: m[(i, j)],
            });
        }
        match out.iter_mut().find(|(e, _)| *e == d) {
            Some((_, acc)) => *acc += m,
            None => out.push((d, m)),
        }
    }
    out.sort_by_key(|(d, _)| *d);
    Ok(out)
}

/// Checks $M_{N-d} = M_d^\mathsf{T}$ (a symmetric block-circulant matrix).
fn symmetric(list: &[Generator], count: usize, what: &str) -> Result<()> {
    let norm: f64 = list
        .iter()
        .map(|(_, m)| m.norm_squared())
        .sum::<f64>()
        .sqrt();
    let zero = DMatrix::zeros(list[0].1.nrows(), list[0].1.ncols());
    let find = |d: usize| list.iter().find(|(e, _)| *e == d).map_or(&zero, |(_, m)| m);
    for (d, m) in list {
        let mirror = find((count - d) % count);
        let asym = (m - mirror.transpose()).norm();
        if asym > super::checks::SYMMETRY_TOLERANCE * norm {
            return Err(Error::NotSymmetric {
                what: format!("{what} (generators {d} and {})", (count - d) % count),
                asymmetry: asym / norm,
            });
        }
    }
    Ok(())
}

impl BlockCirculantProblem {
    /// A problem of `count` groups from the generators of A ($p\times p$), B
    /// ($p\times m_b$), Q, R and S (which may be empty: no cross term).
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] for inconsistent shapes, an empty A or B
    /// list, or an offset not below `count`; [`Error::NotFinite`];
    /// [`Error::NotSymmetric`] unless $Q_{N-d} = Q_d^\mathsf{T}$ and likewise for R.
    ///
    /// # Examples
    /// ```
    /// use nalgebra::dmatrix;
    /// use rispa_core::riccati::{care_block_circulant, BlockCirculantProblem, RiccatiOptions};
    /// // 1000 unit masses in a ring, each tied to its neighbours by a spring.
    /// let count = 1000;
    /// let a0 = dmatrix![0.0, 1.0; -3.0, -1.0];
    /// let a1 = dmatrix![0.0, 0.0; 1.0, 0.0];
    /// let problem = BlockCirculantProblem::new(
    ///     count,
    ///     vec![(0, a0), (1, a1.clone()), (count - 1, a1)],
    ///     vec![(0, dmatrix![0.0; 1.0])],
    ///     vec![(0, dmatrix![1.0, 0.0; 0.0, 1.0])],
    ///     vec![(0, dmatrix![1.0])],
    ///     vec![],
    /// )?;
    /// let sol = care_block_circulant(&problem, &RiccatiOptions::default())?;
    /// assert!(sol.relative_residual < 1e-12);
    /// assert_eq!(sol.closed_loop_eigenvalues.len(), 2 * count);
    /// # Ok::<(), rispa_core::Error>(())
    /// ```
    pub fn new(
        count: usize,
        a: Vec<Generator>,
        b: Vec<Generator>,
        q: Vec<Generator>,
        r: Vec<Generator>,
        s: Vec<Generator>,
    ) -> Result<Self> {
        if count == 0 {
            return Err(Error::dimension("group count", "at least 1", 0));
        }
        let (Some(a0), Some(b0)) = (a.first(), b.first()) else {
            return Err(Error::dimension(
                "generators",
                "at least one block of A and of B",
                "an empty list",
            ));
        };
        let p = a0.1.nrows();
        let mb = b0.1.ncols();
        if p == 0 || mb == 0 {
            return Err(Error::dimension(
                "generator blocks",
                "non-empty",
                "0 rows or columns",
            ));
        }
        let a = merge(a, count, "a", (p, p))?;
        let b = merge(b, count, "b", (p, mb))?;
        let mut q = merge(q, count, "q", (p, p))?;
        let r = merge(r, count, "r", (mb, mb))?;
        let s = merge(s, count, "s", (p, mb))?;
        if q.is_empty() {
            q.push((0, DMatrix::zeros(p, p)));
        }
        if r.is_empty() {
            return Err(Error::NotPositiveDefinite {
                what: "r".into(),
                min_eigenvalue: 0.0,
            });
        }
        symmetric(&q, count, "q")?;
        symmetric(&r, count, "r")?;
        Ok(BlockCirculantProblem {
            count,
            p,
            mb,
            a,
            b,
            q,
            r,
            s,
        })
    }

    /// The generators of dense data in the given grouping, after checking that
    /// the data are exactly block circulant in it.
    pub(crate) fn from_dense(
        problem: &Problem<'_>,
        states: &[Vec<usize>],
        inputs: &[Vec<usize>],
    ) -> Result<Self> {
        let Problem { a, b, q, r, s, .. } = *problem;
        let count = states.len();
        let n = a.nrows();
        let m = b.ncols();
        let p = states.first().map_or(0, |g| g.len());
        let mb = inputs.first().map_or(0, |g| g.len());
        let mut seen_s = vec![false; n];
        let mut seen_u = vec![false; m];
        let partition = inputs.len() == count
            && p > 0
            && mb > 0
            && states.iter().all(|g| g.len() == p)
            && inputs.iter().all(|g| g.len() == mb)
            && count * p == n
            && count * mb == m
            && states
                .iter()
                .flatten()
                .all(|&i| i < n && !std::mem::replace(&mut seen_s[i], true))
            && inputs
                .iter()
                .flatten()
                .all(|&u| u < m && !std::mem::replace(&mut seen_u[u], true));
        if !partition {
            return Err(Error::dimension(
                "structure",
                "equal groups partitioning the states and the inputs",
                format!("{count} state groups, {} input groups", inputs.len()),
            ));
        }
        let gen = |mat: &DMatrix<f64>,
                   rows: &[Vec<usize>],
                   cols: &[Vec<usize>],
                   what: &str|
         -> Result<Vec<Generator>> {
            if let Some((ri, cj, want)) = circulant_mismatch(mat, rows, cols) {
                return Err(Error::dimension(
                    "structure",
                    format!("{what} block circulant in the given groups"),
                    format!("{what}[({ri}, {cj})] = {:e} ≠ {want:e}", mat[(ri, cj)]),
                ));
            }
            // The first block row holds the generators; keep the nonzero ones.
            Ok((0..count)
                .map(|d| (d, super::dense::gather(mat, &rows[0], &cols[d])))
                .filter(|(d, blk)| *d == 0 || blk.iter().any(|v| *v != 0.0))
                .collect())
        };
        let ga = gen(a, states, states, "a")?;
        let gb = gen(b, states, inputs, "b")?;
        let gq = gen(q, states, states, "q")?;
        let gr = gen(r, inputs, inputs, "r")?;
        let gs = match s {
            Some(s) => gen(s, states, inputs, "s")?,
            None => Vec::new(),
        };
        BlockCirculantProblem::new(count, ga, gb, gq, gr, gs)
    }

    /// Number of groups N.
    pub fn count(&self) -> usize {
        self.count
    }

    /// States per group p.
    pub fn states_per_group(&self) -> usize {
        self.p
    }

    /// Inputs per group $m_b$.
    pub fn inputs_per_group(&self) -> usize {
        self.mb
    }
}

/// The first entry of `mat`, with its rows in the groups `rows` and its
/// columns in the groups `cols`, that breaks the block-circulant pattern
/// (block $(i, j)$ equal to block $(0, (j - i) \bmod N)$): its row, its
/// column and the value of the block-row-0 entry it should equal. Compares
/// exactly (a NaN breaks the pattern). The search runs generator by
/// generator ($d$ outer), so that the entry named is the first one of the
/// first broken generator. (Detection, `structure::is_circulant`, only asks
/// whether there is one and sweeps block row by block row instead: in this
/// order it made the coupled 1000-SPA solve about 20 % slower.)
fn circulant_mismatch(
    mat: &DMatrix<f64>,
    rows: &[Vec<usize>],
    cols: &[Vec<usize>],
) -> Option<(usize, usize, f64)> {
    let count = rows.len();
    for d in 0..count {
        // Every other block row must repeat block (0, d).
        for i in 1..count {
            let j = (i + d) % count;
            for (li, &ri) in rows[i].iter().enumerate() {
                for (lj, &cj) in cols[j].iter().enumerate() {
                    let want = mat[(rows[0][li], cols[d][lj])];
                    if mat[(ri, cj)] != want {
                        return Some((ri, cj, want));
                    }
                }
            }
        }
    }
    None
}

/// $e^{2\pi i t/N}$ for $t = 0 \dots N-1$, exact at the quarter points.
fn twiddles(count: usize) -> Vec<Complex64> {
    let mut tw: Vec<Complex64> = (0..=count / 2)
        .map(|t| {
            if t == 0 {
                Complex64::new(1.0, 0.0)
            } else if 2 * t == count {
                Complex64::new(-1.0, 0.0)
            } else if 4 * t == count {
                Complex64::new(0.0, 1.0)
            } else if 4 * t == 3 * count {
                Complex64::new(0.0, -1.0)
            } else {
                let (s, c) = (std::f64::consts::TAU * t as f64 / count as f64).sin_cos();
                Complex64::new(c, s)
            }
        })
        .collect();
    // ω^(N−t) = conj(ω^t): half the sin_cos calls.
    for t in (count / 2 + 1)..count {
        let mirror = tw[count - t].conj();
        tw.push(mirror);
    }
    tw.truncate(count);
    tw
}

/// $\hat M_k$ as a dynamic complex matrix.
fn hat(
    list: &[Generator],
    k: usize,
    tw: &[Complex64],
    rows: usize,
    cols: usize,
) -> DMatrix<Complex64> {
    let count = tw.len();
    let mut out = DMatrix::zeros(rows, cols);
    for (d, m) in list {
        let w = tw[(d * k) % count];
        out.zip_apply(m, |o, v| *o += w * v);
    }
    out
}

/// $\hat M_k$ on the stack.
fn hat_s<const R: usize, const C: usize>(
    list: &[Generator],
    k: usize,
    tw: &[Complex64],
) -> SMatrix<Complex64, R, C> {
    let count = tw.len();
    let mut out = SMatrix::<Complex64, R, C>::zeros();
    for (d, m) in list {
        let w = tw[(d * k) % count];
        for j in 0..C {
            for i in 0..R {
                out[(i, j)] += w * m[(i, j)];
            }
        }
    }
    out
}

/// Per-frequency results, written into flat buffers.
struct Output {
    /// $\hat X_k$, p² entries per frequency k ≤ N/2, column-major.
    x: Vec<Complex64>,
    /// $\hat K_k$, m_b·p entries per frequency.
    k: Vec<Complex64>,
    eigenvalues: Vec<Complex64>,
    /// Summed squared residual pieces over all N frequencies (four for the
    /// CARE, five for the DARE, as in `residual.rs`), then the summed squared
    /// absolute rounding floors.
    parts: Vec<f64>,
}

impl Output {
    /// Empty buffers for the frequencies k ≤ N/2 of `problem`, with `parts`
    /// residual pieces.
    fn new(problem: &BlockCirculantProblem, parts: usize) -> Output {
        let (p, mb, half) = (problem.p, problem.mb, problem.count / 2);
        Output {
            x: vec![Complex64::new(0.0, 0.0); (half + 1) * p * p],
            k: vec![Complex64::new(0.0, 0.0); (half + 1) * mb * p],
            eigenvalues: Vec::with_capacity(problem.count * p),
            parts: vec![0.0; parts],
        }
    }
}

/// Solves a block-circulant CARE by the DFT (see the module docs).
///
/// # Errors
/// As [`super::care`] for the first frequency that fails (with
/// [`Error::NotPositiveDefinite`] / [`Error::NotPositiveSemidefinite`] when $\hat R_k$
/// or the weight at a frequency is not definite), and [`Error::ResidualTooLarge`]
/// if the assembled residual fails the tolerance.
pub fn care_block_circulant(
    problem: &BlockCirculantProblem,
    options: &RiccatiOptions,
) -> Result<BlockCirculantSolution> {
    options.validate()?;
    solve(problem, Equation::Care, options)
}

/// Solves a block-circulant CARE or DARE by the DFT, for valid `options`.
///
/// # Errors
/// As [`care_block_circulant`] and [`dare_block_circulant`].
pub(crate) fn solve(
    problem: &BlockCirculantProblem,
    equation: Equation,
    options: &RiccatiOptions,
) -> Result<BlockCirculantSolution> {
    let count = problem.count;
    let (p, mb) = (problem.p, problem.mb);
    let tw = twiddles(count);
    let half = count / 2;
    // The residual pieces of `residual.rs` and the floor.
    let parts = match equation {
        Equation::Care => 5,
        Equation::Dare => 6,
    };
    let mut out = Output::new(problem, parts);
    let dense = RiccatiOptions {
        exploit_structure: false,
        method: CareMethod::Auto,
        ..*options
    };
    match (equation, p, mb) {
        (Equation::Care, 1, 1) => sweep::<1, 1>(problem, &tw, &dense, &mut out)?,
        (Equation::Care, 1, 2) => sweep::<1, 2>(problem, &tw, &dense, &mut out)?,
        (Equation::Care, 2, 1) => sweep::<2, 1>(problem, &tw, &dense, &mut out)?,
        (Equation::Care, 2, 2) => sweep::<2, 2>(problem, &tw, &dense, &mut out)?,
        _ => {
            for k in 0..=half {
                solve_embedded(problem, k, &tw, &dense, equation, &mut out)?;
            }
        }
    }
    let (relative_residual, residual_floor) = accept_parts(
        &format!("block-circulant {equation} solution"),
        &out.parts,
        equation,
        options,
    )?;
    Ok(BlockCirculantSolution {
        x: inverse_dft(&out.x, count, p, p),
        gain: inverse_dft(&out.k, count, mb, p),
        closed_loop_eigenvalues: out.eigenvalues,
        relative_residual,
        residual_floor,
    })
}

/// $M_d = \frac1N\sum_k \hat M_k\,\omega^{-dk}$ for every entry, from the
/// frequencies $k \le N/2$ (the rest by conjugate symmetry).
fn inverse_dft(hats: &[Complex64], count: usize, rows: usize, cols: usize) -> Vec<DMatrix<f64>> {
    let per = rows * cols;
    let half = count / 2;
    let mut planner = FftPlanner::<f64>::new();
    let fft = planner.plan_fft_forward(count);
    let mut out = vec![DMatrix::zeros(rows, cols); count];
    let mut buf = vec![Complex64::new(0.0, 0.0); count];
    let scale = 1.0 / count as f64;
    for e in 0..per {
        for k in 0..count {
            buf[k] = if k <= half {
                hats[k * per + e]
            } else {
                hats[(count - k) * per + e].conj()
            };
        }
        fft.process(&mut buf);
        let (i, j) = (e % rows, e / rows);
        for (d, v) in buf.iter().enumerate() {
            out[d][(i, j)] = v.re * scale;
        }
    }
    out
}

/// All frequencies for blocks of (P states, M inputs): the self-conjugate ones
/// densely, the others by Newton from the previous frequency, falling back to
/// the real embedding.
fn sweep<const P: usize, const M: usize>(
    problem: &BlockCirculantProblem,
    tw: &[Complex64],
    dense: &RiccatiOptions,
    out: &mut Output,
) -> Result<()> {
    let count = problem.count;
    let half = count / 2;
    let mut previous: Option<SMatrix<Complex64, P, P>> = None;
    for k in 0..=half {
        let self_conjugate = k == 0 || 2 * k == count;
        if !self_conjugate {
            if let Some(x0) = previous {
                if let Some(x) = newton_frequency::<P, M>(problem, k, tw, x0, out) {
                    #[cfg(test)]
                    super::problem::test_hooks::FREQUENCIES_BY_NEWTON
                        .set(super::problem::test_hooks::FREQUENCIES_BY_NEWTON.get() + 1);
                    previous = Some(x);
                    continue;
                }
            }
        }
        solve_embedded(problem, k, tw, dense, Equation::Care, out)?;
        let per = P * P;
        previous = Some(SMatrix::from_fn(|i, j| out.x[k * per + j * P + i]));
    }
    Ok(())
}

/// One frequency by its real form (self-conjugate k: the real problem itself;
/// otherwise the real embedding, which also covers frequency N − k).
fn solve_embedded(
    problem: &BlockCirculantProblem,
    k: usize,
    tw: &[Complex64],
    dense: &RiccatiOptions,
    equation: Equation,
    out: &mut Output,
) -> Result<()> {
    let (p, mb) = (problem.p, problem.mb);
    let count = problem.count;
    let self_conjugate = k == 0 || 2 * k == count;
    let ah = hat(&problem.a, k, tw, p, p);
    let bh = hat(&problem.b, k, tw, p, mb);
    let mut qh = hat(&problem.q, k, tw, p, p);
    let mut rh = hat(&problem.r, k, tw, mb, mb);
    general::hermitize(&mut qh);
    general::hermitize(&mut rh);
    let sh = (!problem.s.is_empty()).then(|| hat(&problem.s, k, tw, p, mb));
    let real = |m: &DMatrix<Complex64>| m.map(|v| v.re);
    let conv = if self_conjugate { real } else { general::embed };
    let (a, b, q, r) = (conv(&ah), conv(&bh), conv(&qh), conv(&rh));
    let s = sh.as_ref().map(conv);
    let block = Problem::new(equation, &a, &b, &q, &r).with_s(s.as_ref());
    let sol = general::solve_unstructured(&block, "s", dense)?;
    let parts = parts_with_floor(&block.residual_parts(&sol.x), sol.residual_floor, equation);
    let (x, gain, eigenvalues) = (sol.x, sol.gain, sol.closed_loop_eigenvalues);
    let sol = Frequency { x, gain };
    // The embedding's norms are √2 times the complex ones: its squared parts
    // count frequencies k and N − k together.
    for (acc, v) in out.parts.iter_mut().zip(parts) {
        *acc += v;
    }
    out.eigenvalues.extend_from_slice(&eigenvalues);
    let per = p * p;
    for j in 0..p {
        for i in 0..p {
            out.x[k * per + j * p + i] = if self_conjugate {
                Complex64::new(sol.x[(i, j)], 0.0)
            } else {
                // X = [[Xr, −Xi], [Xi, Xr]]: average the two copies.
                Complex64::new(
                    0.5 * (sol.x[(i, j)] + sol.x[(p + i, p + j)]),
                    0.5 * (sol.x[(p + i, j)] - sol.x[(i, p + j)]),
                )
            };
        }
    }
    let perk = mb * p;
    for j in 0..p {
        for i in 0..mb {
            out.k[k * perk + j * mb + i] = if self_conjugate {
                Complex64::new(sol.gain[(i, j)], 0.0)
            } else {
                Complex64::new(
                    0.5 * (sol.gain[(i, j)] + sol.gain[(mb + i, p + j)]),
                    0.5 * (sol.gain[(mb + i, j)] - sol.gain[(i, p + j)]),
                )
            };
        }
    }
    Ok(())
}

/// The real solution of one frequency's (embedded) problem.
struct Frequency {
    x: DMatrix<f64>,
    gain: DMatrix<f64>,
}

/// Solves a block-circulant DARE by the DFT: as [`care_block_circulant`],
/// with one real (self-conjugate frequencies) or real-embedded DARE per
/// frequency $k \le N/2$, each by the dense solver and its checks, and the
/// relative residual of the whole problem (as on
/// [`super::RiccatiSolution::relative_residual`]) assembled by Parseval.
///
/// # Errors
/// As [`super::dare`] for the first frequency that fails, and
/// [`Error::ResidualTooLarge`] if the assembled residual fails the tolerance.
pub fn dare_block_circulant(
    problem: &BlockCirculantProblem,
    options: &RiccatiOptions,
) -> Result<BlockCirculantSolution> {
    options.validate()?;
    solve(problem, Equation::Dare, options)
}

fn hermitize_s<const P: usize>(m: &mut SMatrix<Complex64, P, P>) {
    for j in 0..P {
        m[(j, j)].im = 0.0;
        for i in (j + 1)..P {
            let v = 0.5 * (m[(i, j)] + m[(j, i)].conj());
            m[(i, j)] = v;
            m[(j, i)] = v.conj();
        }
    }
}

/// Most Newton steps per frequency before falling back to the dense solver.
const MAX_FREQUENCY_STEPS: usize = 40;

/// Eigenvalues of a 1×1 or 2×2 complex matrix (closed form).
fn small_eigenvalues<const P: usize>(m: &SMatrix<Complex64, P, P>) -> [Complex64; 2] {
    if P == 1 {
        return [m[(0, 0)], m[(0, 0)]];
    }
    let (a, b, c, d) = (m[(0, 0)], m[(0, 1)], m[(1, 0)], m[(1, 1)]);
    let mean = 0.5 * (a + d);
    let disc = complex_sqrt(0.25 * (a - d) * (a - d) + b * c);
    [mean + disc, mean - disc]
}

/// The principal square root by formula (the polar `Complex::sqrt` was the sweep's bottleneck):
/// the larger part from (|z| + |Re z|)/2, the smaller from Im z = 2·Re·Im (no cancellation).
fn complex_sqrt(z: Complex64) -> Complex64 {
    let big = z.re.abs().max(z.im.abs());
    if big == 0.0 || !big.is_finite() {
        return z.sqrt();
    }
    let (re, im) = (z.re / big, z.im / big);
    let hi = (0.5 * (big * (re * re + im * im).sqrt() + z.re.abs())).sqrt();
    let lo = 0.5 * z.im.abs() / hi;
    let (real, imag) = if z.re >= 0.0 { (hi, lo) } else { (lo, hi) };
    Complex64::new(real, if z.im < 0.0 { -imag } else { imag })
}

/// Smallest eigenvalue of a 1×1 or 2×2 Hermitian matrix.
fn hermitian_min<const P: usize>(m: &SMatrix<Complex64, P, P>) -> f64 {
    if P == 1 {
        return m[(0, 0)].re;
    }
    let (a, d) = (m[(0, 0)].re, m[(1, 1)].re);
    0.5 * (a + d) - (0.25 * (a - d) * (a - d) + m[(0, 1)].norm_sqr()).sqrt()
}

/// Solves $A^\mathsf{H}X + XA = -C$ for a Hermitian $C$ and P ≤ 2 in real
/// form: a Hermitian 2×2 X has four real unknowns ($x_{11}$, $x_{22}$,
/// $\operatorname{Re}x_{12}$, $\operatorname{Im}x_{12}$), so the system is 4×4
/// real instead of 4×4 complex. Falls back to [`lyapunov_small`] otherwise.
fn lyapunov_hermitian<const P: usize>(
    a: &SMatrix<Complex64, P, P>,
    c: &SMatrix<Complex64, P, P>,
) -> Option<SMatrix<Complex64, P, P>> {
    if P == 1 {
        let d = 2.0 * a[(0, 0)].re;
        if !(d.abs() > 1e3 * f64::EPSILON * a[(0, 0)].norm_sqr().sqrt()) {
            return None;
        }
        return Some(SMatrix::from_fn(|_, _| {
            Complex64::new(-c[(0, 0)].re / d, 0.0)
        }));
    }
    if P != 2 {
        return lyapunov_small(a, c);
    }
    // L(X) = AᴴX + XA on X = [[x₁, z], [z̄, x₂]], z = u₃ + iu₄, written out:
    // L₁₁ = 2Re(a)x₁ + 2Re(cz), L₂₂ = 2Re(d)x₂ + 2Re(b̄z), L₁₂ = (ā + d)z + c̄x₂ + bx₁.
    let (a11, b12, c21, d22) = (a[(0, 0)], a[(0, 1)], a[(1, 0)], a[(1, 1)]);
    let sum = a11.conj() + d22;
    let mut m = [
        [2.0 * a11.re, 0.0, 2.0 * c21.re, -2.0 * c21.im],
        [0.0, 2.0 * d22.re, 2.0 * b12.re, 2.0 * b12.im],
        [b12.re, c21.re, sum.re, -sum.im],
        [b12.im, -c21.im, sum.im, sum.re],
    ];
    let mut rhs = [-c[(0, 0)].re, -c[(1, 1)].re, -c[(0, 1)].re, -c[(0, 1)].im];
    let scale = m.iter().flatten().fold(0.0f64, |s, v| s.max(v.abs()));
    for col in 0..4 {
        let piv = (col..4).max_by(|&x, &y| m[x][col].abs().total_cmp(&m[y][col].abs()))?;
        if !(m[piv][col].abs() > 1e3 * f64::EPSILON * scale) {
            return None;
        }
        m.swap(col, piv);
        rhs.swap(col, piv);
        for row in (col + 1)..4 {
            let f = m[row][col] / m[col][col];
            for c2 in col..4 {
                m[row][c2] -= f * m[col][c2];
            }
            rhs[row] -= f * rhs[col];
        }
    }
    let mut u = [0.0f64; 4];
    for row in (0..4).rev() {
        let mut v = rhs[row];
        for c2 in (row + 1)..4 {
            v -= m[row][c2] * u[c2];
        }
        u[row] = v / m[row][row];
    }
    Some(SMatrix::from_fn(|i, j| match (i, j) {
        (0, 0) => Complex64::new(u[0], 0.0),
        (1, 1) => Complex64::new(u[1], 0.0),
        (0, 1) => Complex64::new(u[2], u[3]),
        _ => Complex64::new(u[2], -u[3]),
    }))
}

/// Solves $A^\mathsf{H}X + XA = -C$ for P ≤ 2 by its Kronecker form (≤ 4 unknowns),
/// Gaussian elimination with partial pivoting.
fn lyapunov_small<const P: usize>(
    a: &SMatrix<Complex64, P, P>,
    c: &SMatrix<Complex64, P, P>,
) -> Option<SMatrix<Complex64, P, P>> {
    let nn = P * P;
    let mut m = [[Complex64::new(0.0, 0.0); 4]; 4];
    let mut rhs = [Complex64::new(0.0, 0.0); 4];
    // Unknown X_{kl} at k + P l; equation (i, j) at i + P j:
    // Σ_k conj(A_{ki}) X_{kj} + Σ_l X_{il} A_{lj} = −C_{ij}.
    for j in 0..P {
        for i in 0..P {
            let row = i + P * j;
            rhs[row] = -c[(i, j)];
            for k in 0..P {
                m[row][k + P * j] += a[(k, i)].conj();
            }
            for l in 0..P {
                m[row][i + P * l] += a[(l, j)];
            }
        }
    }
    // Pivots by squared moduli (`norm` is a `hypot` call per entry).
    let scale_sq = m
        .iter()
        .take(nn)
        .flat_map(|r| r.iter().take(nn))
        .fold(0.0f64, |s, v| s.max(v.norm_sqr()));
    let floor = 1e3 * f64::EPSILON;
    for col in 0..nn {
        let piv =
            (col..nn).max_by(|&x, &y| m[x][col].norm_sqr().total_cmp(&m[y][col].norm_sqr()))?;
        if !(m[piv][col].norm_sqr() > floor * floor * scale_sq) {
            return None;
        }
        m.swap(col, piv);
        rhs.swap(col, piv);
        for row in (col + 1)..nn {
            let f = m[row][col] / m[col][col];
            for c2 in col..nn {
                let v = m[col][c2];
                m[row][c2] -= f * v;
            }
            let v = rhs[col];
            rhs[row] -= f * v;
        }
    }
    let mut x = [Complex64::new(0.0, 0.0); 4];
    for row in (0..nn).rev() {
        let mut v = rhs[row];
        for c2 in (row + 1)..nn {
            v -= m[row][c2] * x[c2];
        }
        x[row] = v / m[row][row];
    }
    let mut out = SMatrix::<Complex64, P, P>::from_fn(|i, j| x[i + P * j]);
    hermitize_s(&mut out);
    Some(out)
}

/// Frequency k by Newton–Kleinman from `x0`; writes its results and returns
/// $\hat X_k$, or `None` (nothing written) if the fast path does not apply.
#[allow(clippy::too_many_lines)] // numerical kernel: Newton–Kleinman on one fixed-size frequency
fn newton_frequency<const P: usize, const M: usize>(
    problem: &BlockCirculantProblem,
    k: usize,
    tw: &[Complex64],
    x0: SMatrix<Complex64, P, P>,
    out: &mut Output,
) -> Option<SMatrix<Complex64, P, P>> {
    let ah = hat_s::<P, P>(&problem.a, k, tw);
    let bh = hat_s::<P, M>(&problem.b, k, tw);
    let mut qh = hat_s::<P, P>(&problem.q, k, tw);
    let mut rh = hat_s::<M, M>(&problem.r, k, tw);
    hermitize_s(&mut qh);
    hermitize_s(&mut rh);
    let sh = (!problem.s.is_empty()).then(|| hat_s::<P, M>(&problem.s, k, tw));
    // R̂ ≻ 0 (the dense path reports the failure if not).
    let r_max = rh.iter().fold(0.0f64, |s, v| s.max(v.norm()));
    if !(hermitian_min(&rh) > super::checks::R_DEFINITENESS_TOLERANCE * M as f64 * r_max) {
        return None;
    }
    let rinv = rh.try_inverse()?;
    let (at, mut qt) = match &sh {
        Some(sh) => (ah - bh * rinv * sh.adjoint(), qh - sh * rinv * sh.adjoint()),
        None => (ah, qh),
    };
    hermitize_s(&mut qt);
    if !(hermitian_min(&qt) >= -super::checks::PSD_TOLERANCE * qt.norm()) {
        return None;
    }
    let mut g = bh * rinv * bh.adjoint();
    hermitize_s(&mut g);
    let stable = |m: &SMatrix<Complex64, P, P>| small_eigenvalues(m).iter().all(|e| e.re < 0.0);
    let mut x = x0;
    let mut converged = false;
    // Kleinman's iterates stay stabilizing once the start is (and the closed
    // loop of the result is checked below): only the start is tested.
    if !stable(&(at - g * x)) {
        return None;
    }
    for _ in 0..MAX_FREQUENCY_STEPS {
        let ac = at - g * x;
        let rhs = qt + x * g * x;
        let next = lyapunov_hermitian(&ac, &rhs)?;
        let change = (next - x).norm() / next.norm().max(f64::MIN_POSITIVE);
        x = next;
        if !change.is_finite() {
            return None;
        }
        if change <= 1e-10 {
            converged = true;
            break;
        }
    }
    if !converged {
        return None;
    }
    // Checks on the unfolded data: residual, stability, X ⪰ 0.
    let mut f = bh.adjoint() * x;
    if let Some(sh) = &sh {
        f += sh.adjoint();
    }
    let gain = rinv * f;
    let quad = f.adjoint() * gain;
    let ax = ah.adjoint() * x;
    let res = ax + ax.adjoint() - quad + qh;
    // The rounding floor of this frequency's residual (as `residual::care_floor`,
    // on the stack): the solution must reach it, or the dense path takes over.
    let abs_p = |m: &SMatrix<Complex64, P, P>| m.map(|v| v.norm());
    let k_abs = gain.map(|v| v.norm());
    let x_abs = abs_p(&x);
    let t_a = (ah.map(|v| v.norm()).transpose() * x_abs).norm();
    let t_kbx = (k_abs.transpose() * (bh.map(|v| v.norm()).transpose() * x_abs)).norm();
    let t_fk = (f.map(|v| v.norm()).transpose() * k_abs).norm();
    let r_skeel = (rinv.map(|v| v.norm()) * rh.map(|v| v.norm()))
        .row_iter()
        .map(|r| r.sum())
        .fold(0.0, f64::max);
    let floor = f64::EPSILON
        * (2.0 * (P as f64 + 2.0) * (t_a + t_kbx)
            + (M as f64 + 2.0) * r_skeel * t_fk
            + 2.0 * qh.norm());
    let parts = [
        res.norm_squared(),
        qh.norm_squared(),
        ax.norm_squared(),
        quad.norm_squared(),
        floor * floor,
    ];
    if !(parts[0].sqrt() <= floor) {
        return None;
    }
    let closed = ah - bh * gain;
    let eig = small_eigenvalues(&closed);
    if !eig.iter().all(|e| e.re < 0.0) {
        return None;
    }
    if !(hermitian_min(&x) >= -super::problem::SOLUTION_PSD_TOLERANCE * x.norm()) {
        return None;
    }
    // Frequencies k and N − k (the conjugate problem) count alike.
    for (acc, v) in out.parts.iter_mut().zip(parts) {
        *acc += 2.0 * v;
    }
    for e in eig.iter().take(P) {
        out.eigenvalues.push(*e);
        out.eigenvalues.push(e.conj());
    }
    let per = P * P;
    for j in 0..P {
        for i in 0..P {
            out.x[k * per + j * P + i] = x[(i, j)];
        }
    }
    let perk = M * P;
    for j in 0..P {
        for i in 0..M {
            out.k[k * perk + j * M + i] = gain[(i, j)];
        }
    }
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random<const P: usize>(rng: &mut ChaCha8Rng) -> SMatrix<Complex64, P, P> {
        SMatrix::from_fn(|_, _| {
            Complex64::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0))
        })
    }

    fn check<const P: usize>(rng: &mut ChaCha8Rng) {
        let a = random::<P>(rng) - SMatrix::identity() * Complex64::new(3.0, 0.0);
        let mut c = random::<P>(rng);
        c = c + c.adjoint();
        let real_form = lyapunov_hermitian(&a, &c).expect("a stable A gives a unique solution");
        let kronecker = lyapunov_small(&a, &c).expect("a stable A gives a unique solution");
        assert!((real_form - kronecker).norm() < 1e-12 * kronecker.norm());
        let residual = a.adjoint() * real_form + real_form * a + c;
        assert!(residual.norm() < 1e-12 * c.norm());
    }

    /// e^{2πit/N} for every N up to 16, exactly ±1 and ±i at the half and
    /// quarter points.
    #[test]
    fn twiddles_are_the_roots_of_unity() {
        for count in 1..=16 {
            let tw = twiddles(count);
            assert_eq!(tw.len(), count);
            for (t, w) in tw.iter().enumerate() {
                let angle = std::f64::consts::TAU * t as f64 / count as f64;
                let want = Complex64::new(angle.cos(), angle.sin());
                assert!((w - want).norm() < 1e-14, "N = {count}, t = {t}: {w}");
            }
            assert_eq!(tw[0], Complex64::new(1.0, 0.0));
            if count % 2 == 0 {
                assert_eq!(tw[count / 2], Complex64::new(-1.0, 0.0), "N = {count}");
            }
            if count % 4 == 0 {
                assert_eq!(tw[count / 4], Complex64::new(0.0, 1.0), "N = {count}");
                assert_eq!(tw[3 * count / 4], Complex64::new(0.0, -1.0), "N = {count}");
            }
        }
    }

    fn m(rows: usize, cols: usize, v: f64) -> DMatrix<f64> {
        DMatrix::from_element(rows, cols, v)
    }

    /// Repeated offsets add up; Q and R must be symmetric block circulants
    /// to the symmetry tolerance; the accessors give the shape.
    #[test]
    fn generators_are_merged_and_checked() {
        let a = vec![(0, m(2, 2, -1.0)), (1, m(2, 2, 0.25)), (1, m(2, 2, 0.5))];
        let b = vec![(0, m(2, 1, 1.0))];
        let q = vec![(0, DMatrix::identity(2, 2))];
        let r = vec![(0, m(1, 1, 1.0))];
        let merged =
            BlockCirculantProblem::new(5, a, b.clone(), q.clone(), r.clone(), vec![]).unwrap();
        let once = BlockCirculantProblem::new(
            5,
            vec![(1, m(2, 2, 0.75)), (0, m(2, 2, -1.0))],
            b.clone(),
            q.clone(),
            r.clone(),
            vec![],
        )
        .unwrap();
        assert_eq!(merged, once);
        assert_eq!(
            (
                merged.count(),
                merged.states_per_group(),
                merged.inputs_per_group()
            ),
            (5, 2, 1)
        );
        // Q₁ must be Q₄ᵀ: off by 1e-6 of the norm is refused, by 1e-15 is not.
        let q1 = DMatrix::from_row_slice(2, 2, &[0.1, 0.2, 0.3, 0.4]);
        let skew = |e: f64| {
            let mut q4 = q1.transpose();
            q4[(0, 1)] += e;
            vec![(0, DMatrix::identity(2, 2) * 4.0), (1, q1.clone()), (4, q4)]
        };
        let a = vec![(0, m(2, 2, -1.0))];
        let err =
            BlockCirculantProblem::new(5, a.clone(), b.clone(), skew(4e-6), r.clone(), vec![])
                .unwrap_err()
                .to_string();
        assert!(
            err.contains("generators 1 and 4") || err.contains("generators 4 and 1"),
            "{err}"
        );
        BlockCirculantProblem::new(5, a, b, skew(1e-16), r, vec![]).unwrap();
    }

    /// The symmetry check of Q's and R's generators is relative to their
    /// size: the same relative skew is refused or accepted alike whether the
    /// weights are of order 1e-8 or 1e8.
    #[test]
    fn the_symmetry_check_is_relative_to_the_weights() {
        let q1 = DMatrix::from_row_slice(2, 2, &[0.1, 0.2, 0.3, 0.4]);
        let weights = |scale: f64, relative_skew: f64| {
            let mut q4 = q1.transpose() * scale;
            q4[(0, 1)] += relative_skew * 4.0 * scale;
            vec![
                (0, DMatrix::identity(2, 2) * 4.0 * scale),
                (1, q1.clone() * scale),
                (4, q4),
            ]
        };
        let build = |q| {
            BlockCirculantProblem::new(
                5,
                vec![(0, m(2, 2, -1.0))],
                vec![(0, m(2, 1, 1.0))],
                q,
                vec![(0, m(1, 1, 1.0))],
                vec![],
            )
        };
        for scale in [1e-8, 1.0, 1e8] {
            assert!(build(weights(scale, 1e-13)).is_ok(), "scale {scale:e}");
            let err = build(weights(scale, 1e-6)).unwrap_err();
            assert!(
                matches!(err, Error::NotSymmetric { .. }),
                "scale {scale:e}: {err}"
            );
        }
    }

    /// Dense data are read in the given groups only if the groups are equal
    /// in size and partition the states and inputs, with in-range indices.
    #[test]
    fn dense_data_need_a_partition() {
        let (n, mb) = (4, 2);
        let a = DMatrix::from_fn(n, n, |i, j| if i == j { -1.0 } else { 0.1 });
        let b = DMatrix::from_fn(n, mb, |i, j| if i / 2 == j { 1.0 } else { 0.0 });
        let q = DMatrix::identity(n, n);
        let r = DMatrix::identity(mb, mb);
        let inputs = vec![vec![0], vec![1]];
        let from = |states: Vec<Vec<usize>>, inputs: &[Vec<usize>]| {
            let problem = Problem::new(Equation::Care, &a, &b, &q, &r);
            BlockCirculantProblem::from_dense(&problem, &states, inputs)
        };
        let ok = from(vec![vec![0, 1], vec![2, 3]], &inputs).unwrap();
        assert_eq!((ok.count(), ok.states_per_group()), (2, 2));
        for states in [
            vec![vec![0, 1, 2], vec![3]], // unequal groups
            vec![vec![0, 1], vec![1, 3]], // a state twice
            vec![vec![0, 1], vec![2, 4]], // out of range
        ] {
            let err = from(states.clone(), &inputs).unwrap_err().to_string();
            assert!(err.contains("partitioning"), "{states:?}: {err}");
        }
        let err = from(vec![vec![0, 1], vec![2, 3]], &[vec![0], vec![2]])
            .unwrap_err()
            .to_string();
        assert!(err.contains("partitioning"), "{err}");
    }

    #[test]
    fn hermitian_real_form_matches_the_kronecker_form() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for _ in 0..50 {
            check::<1>(&mut rng);
            check::<2>(&mut rng);
        }
    }

    /// On a well-conditioned ring of eight groups, every frequency that is
    /// not its own conjugate (k = 1, 2, 3) is solved by Newton from its
    /// neighbour's X, for each of the four small group shapes, and the result
    /// is the dense solver's: the fast path is taken, not only its fallback.
    #[test]
    fn small_groups_take_the_newton_path_at_every_frequency() {
        use crate::riccati::test_hooks::FREQUENCIES_BY_NEWTON;
        let (seed, mut rng) = crate::riccati::seeded_rng();
        let count = 8;
        // The last case weights only the first state of each group: Q̂ is
        // singular at every frequency, which the fast path must still take.
        for (p, mb, singular_q) in [
            (1, 1, false),
            (1, 2, false),
            (2, 1, false),
            (2, 2, false),
            (2, 1, true),
        ] {
            let mut draw = |r: usize, c: usize, size: f64| {
                DMatrix::from_fn(r, c, |_, _| size * rng.random_range(-1.0..1.0))
            };
            let a0 = draw(p, p, 0.3) - DMatrix::identity(p, p);
            let a1 = draw(p, p, 0.2);
            let b0 = draw(p, mb, 0.5) + DMatrix::from_element(p, mb, 1.0);
            let mut q0 = DMatrix::identity(p, p);
            if singular_q {
                q0[(p - 1, p - 1)] = 0.0;
            }
            let problem = BlockCirculantProblem::new(
                count,
                vec![(0, a0), (1, a1)],
                vec![(0, b0)],
                vec![(0, q0.clone())],
                vec![(0, DMatrix::identity(mb, mb))],
                vec![],
            )
            .unwrap();
            FREQUENCIES_BY_NEWTON.set(0);
            let fast = care_block_circulant(&problem, &RiccatiOptions::default()).unwrap();
            assert_eq!(
                FREQUENCIES_BY_NEWTON.get(),
                3,
                "seed {seed}: p = {p}, m = {mb}, singular Q: {singular_q}"
            );
            // The same problem through the dense solver.
            let dense_of = |g: &[(usize, DMatrix<f64>)], rows: usize, cols: usize| {
                let mut blocks = vec![DMatrix::zeros(rows, cols); count];
                for (d, m) in g {
                    blocks[*d] += m;
                }
                expand(&blocks)
            };
            let a = dense_of(&problem.a, p, p);
            let b = dense_of(&problem.b, p, mb);
            let q = dense_of(&problem.q, p, p);
            let r = DMatrix::identity(count * mb, count * mb);
            let options = RiccatiOptions {
                exploit_structure: false,
                ..RiccatiOptions::default()
            };
            let slow = crate::riccati::care_with(&a, &b, &q, &r, None, &options).unwrap();
            let difference = (fast.x_dense() - &slow.x).norm() / slow.x.norm();
            assert!(
                difference < 1e-10,
                "seed {seed}: p = {p}, m = {mb}: {difference:e}"
            );
        }
    }

    /// The closed forms for P ≤ 2 against what an eigenvalue must satisfy:
    /// the two sum to the trace and multiply to the determinant (Vieta), and
    /// the smallest eigenvalue of a Hermitian matrix makes M − λI singular
    /// and lies below both diagonal entries.
    #[test]
    fn closed_form_eigenvalues_satisfy_their_equations() {
        let (seed, mut rng) = crate::riccati::seeded_rng();
        for _ in 0..200 {
            let m = random::<2>(&mut rng) * Complex64::new(rng.random_range(0.1..10.0), 0.0);
            let scale = m.norm();
            let [e1, e2] = small_eigenvalues(&m);
            let (trace, det) = (m.trace(), m.determinant());
            assert!(
                (e1 + e2 - trace).norm() <= 1e-13 * scale,
                "seed {seed}: {m}"
            );
            assert!(
                (e1 * e2 - det).norm() <= 1e-13 * scale * scale,
                "seed {seed}: {m}"
            );
            let h = m + m.adjoint();
            let low = hermitian_min(&h);
            let shifted = h - SMatrix::<Complex64, 2, 2>::identity() * Complex64::new(low, 0.0);
            assert!(
                shifted.determinant().norm() <= 1e-12 * h.norm() * h.norm(),
                "seed {seed}: {h}"
            );
            assert!(low <= h[(0, 0)].re.min(h[(1, 1)].re) + 1e-13 * h.norm());
        }
        let one = SMatrix::<Complex64, 1, 1>::new(Complex64::new(-2.0, 0.5));
        assert_eq!(small_eigenvalues(&one), [one[(0, 0)], one[(0, 0)]]);
        assert_eq!(hermitian_min(&(one + one.adjoint())), -4.0);
    }

    /// A Lyapunov operator that is singular to working precision relative
    /// to the size of A has no reliable solution: the real form refuses it
    /// (the caller then falls back) instead of dividing by a rounding error.
    #[test]
    fn lyapunov_real_form_refuses_an_operator_singular_to_its_scale() {
        let c2 = SMatrix::<Complex64, 2, 2>::identity();
        // A stiff A whose slow mode's eigenvalue pair sums to 2e-10: a pivot
        // far below 1e3·ε times the largest entry, 2e6.
        let stiff = SMatrix::<Complex64, 2, 2>::new(
            Complex64::new(-1e6, 0.0),
            Complex64::new(0.0, 0.0),
            Complex64::new(0.0, 0.0),
            Complex64::new(1e-10, 0.5),
        );
        assert_eq!(lyapunov_hermitian(&stiff, &c2), None);
        // The same slow mode beside a mode of size 1 is well within reach.
        let mild = SMatrix::<Complex64, 2, 2>::new(
            Complex64::new(-1.0, 0.0),
            Complex64::new(0.0, 0.0),
            Complex64::new(0.0, 0.0),
            Complex64::new(-1e-9, 0.5),
        );
        let x = lyapunov_hermitian(&mild, &c2).expect("a solvable operator");
        let residual = mild.adjoint() * x + x * mild + c2;
        assert!(residual.norm() <= 1e-6 * x.norm(), "{residual}");
        let c1 = SMatrix::<Complex64, 1, 1>::identity();
        let near_axis = SMatrix::<Complex64, 1, 1>::new(Complex64::new(1e-14, 1.0));
        assert_eq!(lyapunov_hermitian(&near_axis, &c1), None);
        let off_axis = SMatrix::<Complex64, 1, 1>::new(Complex64::new(-1e-9, 1.0));
        let x = lyapunov_hermitian(&off_axis, &c1).expect("a solvable operator");
        assert!((x[(0, 0)].re - 0.5e9).abs() <= 1e-6 * 0.5e9, "{x}");
    }

    #[test]
    fn algebraic_square_root_matches_the_polar_one() {
        for (re, im) in [
            (4.0, 0.0),
            (-4.0, 0.0),
            (0.0, 2.0),
            (3.0, -4.0),
            (-1e-300, 1e-300),
            (1e200, -1e200),
            // A small imaginary part beside a large real one, either sign:
            // the part found by cancellation would be 0 or off by 1e-6.
            (-1.0, 1e-10),
            (-1.0, -1e-10),
            (1.0, 1e-10),
            (-3.0, 2e-17),
            (-0.0, 0.0),
        ] {
            let z = Complex64::new(re, im);
            let (ours, polar) = (complex_sqrt(z), z.sqrt());
            assert!(
                (ours - polar).norm() <= 1e-14 * polar.norm(),
                "{z}: {ours} vs {polar}"
            );
        }
    }
}
