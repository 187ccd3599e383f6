//! Kernels of the dense Riccati paths: matrix products, inverses, LU solves,
//! closed-loop eigenvalues, and the Lyapunov (Newton–Kleinman) and Stein
//! (Hewer) solves of the refinement steps; the checked descriptor matrix E,
//! symmetrization, the Hamiltonian's balancing and gathering of submatrices.
//! With `schur.rs` this is the bottom of `riccati/`: it uses no other part of
//! it (nor `lyapunov.rs` or `linalg.rs`, which build on it).
//!
//! Small matrices stay with nalgebra and the in-place Gauss–Jordan inverse;
//! from [`BLOCKED_ORDER`] on, products, LU and eigenvalues go to `faer`'s
//! blocked SIMD kernels, and the Gauss–Jordan inverse is blocked so that its
//! flops are `faer` products. The profile of a 500-state CARE before this
//! split spent three quarters of its time in unblocked Hessenberg/QR sweeps
//! and `matrixmultiply` products outside the sign iteration itself.

use crate::error::{Error, Result};
use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};
use nalgebra::{DMatrix, LU};

/// Order from which products, inverses and eigenvalues use `faer`; below it
/// the dispatch costs more than the blocking gains (measured at 10 to 100
/// states with `benches/riccati.rs`).
pub(crate) const BLOCKED_ORDER: usize = 48;

pub(crate) fn view(a: &DMatrix<f64>) -> MatRef<'_, f64> {
    MatRef::from_column_major_slice(a.as_slice(), a.nrows(), a.ncols())
}

fn big(dims: &[usize]) -> bool {
    dims.iter().any(|&d| d >= BLOCKED_ORDER)
}

/// $\operatorname{op}(A)\operatorname{op}(B)$, with op the transpose where
/// `ta`/`tb` ask for it.
pub(crate) fn product(a: &DMatrix<f64>, ta: bool, b: &DMatrix<f64>, tb: bool) -> DMatrix<f64> {
    let (rows, inner) = if ta {
        (a.ncols(), a.nrows())
    } else {
        (a.nrows(), a.ncols())
    };
    let cols = if tb { b.nrows() } else { b.ncols() };
    if !big(&[rows, inner, cols]) {
        return match (ta, tb) {
            (false, false) => a * b,
            (true, false) => a.tr_mul(b),
            (false, true) => a * b.transpose(),
            (true, true) => (b * a).transpose(),
        };
    }
    let mut out = DMatrix::<f64>::zeros(rows, cols);
    let lhs = if ta { view(a).transpose() } else { view(a) };
    let rhs = if tb { view(b).transpose() } else { view(b) };
    let dst = MatMut::from_column_major_slice_mut(out.as_mut_slice(), rows, cols);
    matmul(dst, Accum::Replace, lhs, rhs, 1.0, Par::Seq);
    out
}

/// Inverts square column-major matrices of one order in place, reusing its
/// buffers: Gauss–Jordan with partial pivoting, blocked by column panels from
/// [`BLOCKED_ORDER`] on.
pub(crate) struct Inverter {
    n: usize,
    pivots: Vec<usize>,
    column: Vec<f64>,
    /// The pivot rows of the columns outside a panel (blocked path).
    rows: Vec<f64>,
}

impl Inverter {
    pub(crate) fn new(n: usize) -> Self {
        Inverter {
            n,
            pivots: vec![0; n],
            column: vec![0.0; n],
            rows: if n >= BLOCKED_ORDER {
                vec![0.0; panel_width(n) * n]
            } else {
                Vec::new()
            },
        }
    }

    /// Replaces `a` by its inverse and returns $\ln|\det a|$, or `None` if a
    /// pivot is zero or not finite.
    pub(crate) fn invert(&mut self, a: &mut [f64]) -> Option<f64> {
        let n = self.n;
        if n >= BLOCKED_ORDER {
            return blocked_gauss_jordan(a, n, &mut self.pivots, &mut self.column, &mut self.rows);
        }
        gauss_jordan(a, n, &mut self.pivots, &mut self.column)
    }
}

/// Columns per panel of the blocked Gauss–Jordan inverse: narrow panels
/// (less scalar work) for small orders, wide ones (better products) for large
/// ones; measured at n = 200 and 1000.
fn panel_width(n: usize) -> usize {
    if n <= 320 {
        16
    } else {
        32
    }
}

/// Blocked in-place Gauss–Jordan inverse with partial pivoting (the panel
/// form of Quintana-Ortí et al., 2001). For each panel of columns:
/// the scalar Gauss–Jordan steps on the panel alone (pivot rows swapped across
/// the whole matrix), which turn it into $[-A_{01}A_{11}^{-1}; A_{11}^{-1};
/// -A_{21}A_{11}^{-1}]$; then every other column $C$ takes the deferred steps at
/// once, $A_{:,C} \leftarrow A_{:,C} + P\,R$ with $R$ the old pivot rows of $C$
/// (zeroed first) and $P$ the panel: one matrix product, which is where the
/// 2n³ flops go, at `faer`'s product speed (about three times its LU-based
/// inverse at n = 200). Returns $\ln|\det a|$ or `None` at a zero pivot.
fn blocked_gauss_jordan(
    a: &mut [f64],
    n: usize,
    pivots: &mut [usize],
    column: &mut [f64],
    rows: &mut [f64],
) -> Option<f64> {
    let mut log_det = 0.0;
    let mut k = 0;
    while k < n {
        let nb = panel_width(n).min(n - k);
        let (left, rest) = a.split_at_mut(k * n);
        let (panel, right) = rest.split_at_mut(nb * n);
        // Scalar steps on the panel's columns only.
        for jj in 0..nb {
            let j = k + jj;
            let mut p = j;
            let mut best = panel[jj * n + j].abs();
            for i in (j + 1)..n {
                let v = panel[jj * n + i].abs();
                if v > best {
                    best = v;
                    p = i;
                }
            }
            if !(best > 0.0 && best.is_finite()) {
                return None;
            }
            pivots[j] = p;
            if p != j {
                for part in [&mut *left, &mut *panel, &mut *right] {
                    for col in part.chunks_exact_mut(n) {
                        col.swap(j, p);
                    }
                }
            }
            log_det += best.ln();
            let r = 1.0 / panel[jj * n + j];
            column.copy_from_slice(&panel[jj * n..(jj + 1) * n]);
            column[j] = 0.0;
            panel[jj * n..(jj + 1) * n].fill(0.0);
            panel[jj * n + j] = 1.0;
            for col in panel.chunks_exact_mut(n) {
                let ajc = col[j] * r;
                if ajc != 0.0 {
                    for (x, f) in col.iter_mut().zip(column.iter()) {
                        *x -= f * ajc;
                    }
                }
                col[j] = ajc;
            }
        }
        // The deferred steps on the other columns: C += P R.
        let panel_ref = MatRef::from_column_major_slice(panel, n, nb);
        for part in [&mut *left, &mut *right] {
            let cols = part.len() / n;
            if cols == 0 {
                continue;
            }
            let r_buf = &mut rows[..nb * cols];
            for (c, col) in part.chunks_exact_mut(n).enumerate() {
                r_buf[c * nb..(c + 1) * nb].copy_from_slice(&col[k..k + nb]);
                col[k..k + nb].fill(0.0);
            }
            matmul(
                MatMut::from_column_major_slice_mut(part, n, cols),
                Accum::Add,
                panel_ref,
                MatRef::from_column_major_slice(r_buf, nb, cols),
                1.0,
                Par::Seq,
            );
        }
        k += nb;
    }
    undo_interchanges(a, n, pivots);
    Some(log_det)
}

/// The row interchanges of a Gauss–Jordan inverse, undone on the columns of
/// the inverse: $(PA)^{-1}P = A^{-1}$.
fn undo_interchanges(a: &mut [f64], n: usize, pivots: &[usize]) {
    for k in (0..n).rev() {
        let p = pivots[k];
        if p != k {
            let (lo, hi) = (k.min(p), k.max(p));
            let (left, right) = a.split_at_mut(hi * n);
            left[lo * n..(lo + 1) * n].swap_with_slice(&mut right[..n]);
        }
    }
}

/// In-place Gauss–Jordan inverse with partial pivoting of the column-major
/// n×n `a`; returns $\ln|\det a|$, or `None` at a zero or non-finite pivot.
fn gauss_jordan(a: &mut [f64], n: usize, pivots: &mut [usize], column: &mut [f64]) -> Option<f64> {
    // |det| as a running product, folded into its logarithm before it could
    // overflow or underflow (one `ln` per many pivots instead of one each).
    let mut log_det = 0.0;
    let mut magnitude = 1.0f64;
    for k in 0..n {
        let mut p = k;
        let mut best = a[k * n + k].abs();
        for i in (k + 1)..n {
            let v = a[k * n + i].abs();
            if v > best {
                best = v;
                p = i;
            }
        }
        if !(best > 0.0 && best.is_finite()) {
            return None;
        }
        pivots[k] = p;
        if p != k {
            for j in 0..n {
                a.swap(j * n + k, j * n + p);
            }
        }
        if (1e-100..=1e100).contains(&best) {
            magnitude *= best;
        } else {
            log_det += best.ln();
        }
        if !(1e-150..=1e150).contains(&magnitude) {
            log_det += magnitude.ln();
            magnitude = 1.0;
        }
        let r = 1.0 / a[k * n + k];
        column.copy_from_slice(&a[k * n..(k + 1) * n]);
        column[k] = 0.0;
        // Column k becomes e_k, so that the update below writes its inverse column.
        a[k * n..(k + 1) * n].fill(0.0);
        a[k * n + k] = 1.0;
        for j in 0..n {
            let col = &mut a[j * n..(j + 1) * n];
            let akj = col[k] * r;
            // column[k] is 0, so the update leaves row k alone; writing it
            // after the vector loop (not before) avoids a store-to-load stall.
            if akj != 0.0 {
                for (x, f) in col.iter_mut().zip(column.iter()) {
                    *x -= f * akj;
                }
            }
            col[k] = akj;
        }
    }
    undo_interchanges(a, n, pivots);
    Some(log_det + magnitude.ln())
}

/// Most steps of the Lyapunov sign iteration; a stable closed loop needs
/// about ten with determinant scaling.
const MAX_LYAPUNOV_SIGN_STEPS: usize = 40;

/// The Lyapunov sign iteration stops after the step whose relative change of
/// $F_k$ falls to this: the error left is about its square (1e-8 relative), far
/// more than a Newton correction needs, since the correction is itself about
/// the size of the residual it removes.
const LYAPUNOV_SIGN_TOLERANCE: f64 = 1e-4;

/// Solves $F^\mathsf{T}X + XF + Q = 0$ for a stable $F$ by the matrix sign
/// function (Roberts): $F_{k+1} = \tfrac12(cF_k + (cF_k)^{-1})$,
/// $Q_{k+1} = \tfrac12(cQ_k + (cF_k)^{-\mathsf{T}}(cQ_k)(cF_k)^{-1})$ from
/// $F_0 = F$, $Q_0 = Q$, with the determinant scaling $c = |\det F_k|^{-1/n}$;
/// $F_k \to -I$ and $Q_k \to 2X$ quadratically.
///
/// One inverse and two products per step, all blocked: cheaper than a Schur
/// form for the Newton–Kleinman correction, which needs only a few correct
/// digits. Returns `None` when an iterate is singular, a value is not finite
/// or the iteration does not converge (F not stable); the caller then falls
/// back to Bartels–Stewart. The caller checks the Riccati residual, so the
/// answer is never trusted unchecked.
pub(crate) fn lyapunov_sign(f: &DMatrix<f64>, q: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = f.nrows();
    if n == 0 {
        return Some(DMatrix::zeros(0, 0));
    }
    let mut fk = f.as_slice().to_vec();
    let mut qk = q.as_slice().to_vec();
    let mut inv = vec![0.0; n * n];
    let mut w = vec![0.0; n * n];
    let mut t = vec![0.0; n * n];
    let mut inverter = Inverter::new(n);
    let mut scaling = true;
    for _ in 0..MAX_LYAPUNOV_SIGN_STEPS {
        inv.copy_from_slice(&fk);
        let log_det = inverter.invert(&mut inv)?;
        let c = if scaling {
            (-log_det / n as f64).exp()
        } else {
            1.0
        };
        let inv_c = 1.0 / c;
        {
            let inv_ref = MatRef::from_column_major_slice(&inv, n, n);
            let q_ref = MatRef::from_column_major_slice(&qk, n, n);
            let w_mut = MatMut::from_column_major_slice_mut(&mut w, n, n);
            matmul(w_mut, Accum::Replace, q_ref, inv_ref, 1.0, Par::Seq);
            let w_ref = MatRef::from_column_major_slice(&w, n, n);
            let t_mut = MatMut::from_column_major_slice_mut(&mut t, n, n);
            matmul(
                t_mut,
                Accum::Replace,
                inv_ref.transpose(),
                w_ref,
                1.0,
                Par::Seq,
            );
        }
        for j in 0..n {
            for i in 0..=j {
                let sym = 0.5 * (t[j * n + i] + t[i * n + j]);
                let upper = 0.5 * (c * 0.5 * (qk[j * n + i] + qk[i * n + j]) + sym * inv_c);
                qk[j * n + i] = upper;
                qk[i * n + j] = upper;
            }
        }
        let (mut diff, mut norm) = (0.0, 0.0);
        for (x, v) in fk.iter_mut().zip(&inv) {
            let next = 0.5 * (c * *x + v * inv_c);
            diff += (next - *x).abs();
            norm += next.abs();
            *x = next;
        }
        let change = diff / norm;
        if !change.is_finite() || !qk.iter().all(|v| v.is_finite()) {
            return None;
        }
        if change <= LYAPUNOV_SIGN_TOLERANCE {
            // The limit is sign(F): −I only if F is stable.
            let trace: f64 = (0..n).map(|i| fk[i * n + i]).sum();
            if !((trace + n as f64).abs() < 0.5) {
                return None;
            }
            return Some(DMatrix::from_vec(n, n, qk).map(|v| 0.5 * v));
        }
        if change < 1e-2 {
            scaling = false;
        }
    }
    None
}

/// Solves $WY = C$ for each right-hand side, $W$ square, by one LU with
/// partial pivoting (nalgebra's below [`BLOCKED_ORDER`], `faer`'s blocked one
/// from there on). `None` if $W$ is singular.
pub(crate) fn lu_solve(w: &DMatrix<f64>, rhs: &[&DMatrix<f64>]) -> Option<Vec<DMatrix<f64>>> {
    let n = w.nrows();
    if n < BLOCKED_ORDER {
        let lu = w.clone().lu();
        return rhs.iter().map(|c| lu.solve(c)).collect();
    }
    let lu = view(w).partial_piv_lu();
    let u = lu.U();
    if (0..n).any(|i| !(u[(i, i)] != 0.0 && u[(i, i)].is_finite())) {
        return None;
    }
    Some(
        rhs.iter()
            .map(|c| {
                let mut out = (*c).clone();
                let cols = out.ncols();
                let dst = MatMut::from_column_major_slice_mut(out.as_mut_slice(), n, cols);
                faer::linalg::solvers::SolveCore::solve_in_place_with_conj(
                    &lu,
                    faer::Conj::No,
                    dst,
                );
                out
            })
            .collect(),
    )
}

/// Most squarings of the Smith iteration: $2^{60}$ terms of the series cover
/// any spectral radius distinguishable from 1.
const MAX_SMITH_STEPS: usize = 60;

/// Solves the Stein equation $A^\mathsf{T}XA - X + Q = 0$ for a Schur-stable A
/// by Smith's doubling: $X = \sum_k (A^\mathsf{T})^kQA^k$, summed as
/// $X \leftarrow X + A_j^\mathsf{T}XA_j$, $A_{j+1} = A_j^2$, so that step j adds
/// $2^j$ terms. Three products per step, all blocked. Stops once a step adds
/// less than `LYAPUNOV_SIGN_TOLERANCE`² of X (the accuracy a Hewer correction
/// needs); `None` if it does not (A not stable) or a value is not finite.
pub(crate) fn stein_smith(a: &DMatrix<f64>, q: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let mut x = q.clone();
    let mut ak = a.clone();
    let tolerance = LYAPUNOV_SIGN_TOLERANCE * LYAPUNOV_SIGN_TOLERANCE;
    for _ in 0..MAX_SMITH_STEPS {
        let term = product(&ak, true, &product(&x, false, &ak, false), false);
        let (added, total) = (term.norm(), x.norm());
        x += term;
        if !(added.is_finite() && total.is_finite()) {
            return None;
        }
        if added <= tolerance * x.norm() {
            symmetrize(&mut x);
            return Some(x);
        }
        ak = product(&ak, false, &ak, false);
    }
    None
}

/// Replaces `x` by $(X + X^\mathsf{T})/2$.
pub(crate) fn symmetrize(x: &mut DMatrix<f64>) {
    let n = x.nrows();
    for j in 0..n {
        for i in (j + 1)..n {
            let v = 0.5 * (x[(i, j)] + x[(j, i)]);
            x[(i, j)] = v;
            x[(j, i)] = v;
        }
    }
}

pub(crate) fn symmetrized(m: &DMatrix<f64>) -> DMatrix<f64> {
    let mut m = m.clone();
    symmetrize(&mut m);
    m
}

/// The reciprocal 1-norm condition number of a small square matrix (from its
/// inverse; 0 if it has none).
pub(crate) fn reciprocal_condition(m: &DMatrix<f64>) -> f64 {
    let norm1 = |m: &DMatrix<f64>| m.column_iter().map(|c| c.lp_norm(1)).fold(0.0, f64::max);
    match m.clone().try_inverse() {
        Some(inv) if inv.iter().all(|v| v.is_finite()) => 1.0 / (norm1(m) * norm1(&inv)),
        _ => 0.0,
    }
}

/// The reciprocal condition number below which E counts as singular
/// ($n\varepsilon$ times this; the residual check on the original data judges the rest).
pub const E_CONDITION_LIMIT: f64 = 1e3;

/// A checked, nonsingular E (None when absent or exactly the identity) with its LU.
pub(crate) struct Descriptor {
    pub e: DMatrix<f64>,
    lu: LU<f64, nalgebra::Dyn, nalgebra::Dyn>,
}

impl Descriptor {
    /// Checks E: n×n, finite, nonsingular. The identity gives None.
    pub(crate) fn new(e: Option<&DMatrix<f64>>, n: usize) -> Result<Option<Descriptor>> {
        let Some(e) = e else {
            return Ok(None);
        };
        if e.shape() != (n, n) {
            return Err(Error::dimension(
                "e",
                format!("{n}×{n}"),
                format!("{}×{}", e.nrows(), e.ncols()),
            ));
        }
        if let Some(v) = e.iter().find(|v| !v.is_finite()) {
            return Err(Error::NotFinite {
                what: "e".into(),
                value: *v,
            });
        }
        if *e == DMatrix::identity(n, n) {
            return Ok(None);
        }
        let rcond = reciprocal_condition(e);
        if !(rcond > E_CONDITION_LIMIT * n as f64 * f64::EPSILON) {
            return Err(Error::Singular {
                what: "e".into(),
                reciprocal_condition: rcond,
            });
        }
        Ok(Some(Descriptor {
            e: e.clone(),
            lu: e.clone().lu(),
        }))
    }

    /// $E^{-1}M$.
    pub(crate) fn solve(&self, m: &DMatrix<f64>) -> Result<DMatrix<f64>> {
        self.lu.solve(m).ok_or_else(|| Error::Singular {
            what: "e".into(),
            reciprocal_condition: 0.0,
        })
    }

    /// $X = E^{-\mathsf{T}}YE^{-1}$, symmetric.
    pub(crate) fn unreduce(&self, y: &DMatrix<f64>) -> Result<DMatrix<f64>> {
        // Z = E⁻ᵀY, then X = Z E⁻¹ = (E⁻ᵀ Zᵀ)ᵀ.
        let z = self.lu.solve_transposed(y)?;
        let mut x = self.lu.solve_transposed(&z.transpose())?.transpose();
        symmetrize(&mut x);
        Ok(x)
    }
}

/// `LU::solve` of the transposed system, which nalgebra does not offer directly.
trait SolveTransposed {
    fn solve_transposed(&self, b: &DMatrix<f64>) -> Result<DMatrix<f64>>;
}

impl SolveTransposed for LU<f64, nalgebra::Dyn, nalgebra::Dyn> {
    fn solve_transposed(&self, b: &DMatrix<f64>) -> Result<DMatrix<f64>> {
        // Aᵀy = b with PA = LU: Uᵀ Lᵀ P y = b.
        let (p, l, u) = self.clone().unpack();
        let mut w = b.clone();
        let singular = || Error::Singular {
            what: "e".into(),
            reciprocal_condition: 0.0,
        };
        if !u.tr_solve_upper_triangular_mut(&mut w) {
            return Err(singular());
        }
        if !l.tr_solve_lower_triangular_mut(&mut w) {
            return Err(singular());
        }
        p.inv_permute_rows(&mut w);
        Ok(w)
    }
}

/// `m[rows, cols]` as a new matrix.
pub(crate) fn gather(m: &DMatrix<f64>, rows: &[usize], cols: &[usize]) -> DMatrix<f64> {
    DMatrix::from_fn(rows.len(), cols.len(), |i, j| m[(rows[i], cols[j])])
}

/// Diagonal state scaling (powers of two) that balances the Hamiltonian
/// $\begin{bmatrix}\tilde A & -G\\\\ -\tilde Q & -\tilde A^\mathsf{T}\end{bmatrix}$ by the
/// symplectic similarity $\mathrm{diag}(T^{-1}, T)$.
///
/// For state i, scaling by f multiplies column i of $\tilde A$ and row/column i of
/// $\tilde Q$ by f, and row i of $\tilde A$ and row/column i of $G$ by 1/f; f is
/// chosen, Parlett–Reinsch style, to bring the two 1-norm sums together. The
/// diagonal entries $\tilde Q_{ii}$ and $G_{ii}$ scale by f² and 1/f², so the
/// step that balances the off-diagonal sums (f² = row/column) would overshoot
/// a state they dominate by twice the exponent, and flip back and forth: the
/// step is halved while that lowers the state's exact new sum.
pub(crate) fn balance(a: &DMatrix<f64>, g: &DMatrix<f64>, q: &DMatrix<f64>) -> Vec<f64> {
    let n = a.nrows();
    let mut t = vec![1.0f64; n];
    for _sweep in 0..30 {
        let mut changed = false;
        for i in 0..n {
            // Column (Ã, Q̃) and row (Ã, G) sums, their diagonal parts apart.
            let (mut c, mut r) = (0.0, 0.0);
            for j in 0..n {
                if j != i {
                    c += a[(j, i)].abs() * t[i] / t[j];
                    r += a[(i, j)].abs() * t[j] / t[i];
                    c += q[(i, j)].abs() * t[i] * t[j];
                    r += g[(i, j)].abs() / (t[i] * t[j]);
                }
            }
            let c_diag = q[(i, i)].abs() * t[i] * t[i];
            let r_diag = g[(i, i)].abs() / (t[i] * t[i]);
            let (column, row) = (c + c_diag, r + r_diag);
            if column == 0.0 || row == 0.0 || !column.is_finite() || !row.is_finite() {
                continue;
            }
            let sum_after = |k: f64| {
                let f = 2f64.powi(k as i32);
                c * f + c_diag * f * f + r / f + r_diag / (f * f)
            };
            let mut k = (0.5 * (row / column).log2()).round();
            while k.abs() >= 2.0 && sum_after((k / 2.0).trunc()) < sum_after(k) {
                k = (k / 2.0).trunc();
            }
            if k == 0.0 {
                continue;
            }
            let new_t = t[i] * 2f64.powi(k as i32);
            if !(2f64.powi(-300)..=2f64.powi(300)).contains(&new_t) {
                continue;
            }
            if sum_after(k) < 0.95 * (column + row) {
                t[i] = new_t;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    t
}

/// Fails unless `a` is `rows`×`cols`.
pub(crate) fn shape(what: &str, a: &DMatrix<f64>, rows: usize, cols: usize) -> Result<()> {
    if a.shape() != (rows, cols) {
        return Err(Error::dimension(
            what,
            format!("{rows}×{cols}"),
            format!("{}×{}", a.nrows(), a.ncols()),
        ));
    }
    Ok(())
}

/// Fails at the first entry of `a` that is not finite, naming it.
pub(crate) fn finite(what: &str, a: &DMatrix<f64>) -> Result<()> {
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            let v = a[(i, j)];
            if !v.is_finite() {
                return Err(Error::NotFinite {
                    what: format!("{what}[({i}, {j})]"),
                    value: v,
                });
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random(rows: usize, cols: usize, rng: &mut ChaCha8Rng) -> DMatrix<f64> {
        DMatrix::from_fn(rows, cols, |_, _| rng.random_range(-1.0..1.0))
    }

    /// A random matrix shifted to be stable.
    fn stable(n: usize, rng: &mut ChaCha8Rng) -> DMatrix<f64> {
        let a = random(n, n, rng);
        let shift = a.norm() + 0.1;
        a - DMatrix::identity(n, n) * shift
    }

    #[test]
    fn products_match_nalgebra_on_both_sides_of_the_blocking_order() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for (r, k, c) in [(3, 4, 5), (60, 7, 50), (50, 50, 50)] {
            let a = random(r, k, &mut rng);
            let b = random(k, c, &mut rng);
            let at = a.transpose();
            let bt = b.transpose();
            let want = &a * &b;
            for got in [
                product(&a, false, &b, false),
                product(&at, true, &b, false),
                product(&a, false, &bt, true),
                product(&at, true, &bt, true),
            ] {
                assert!((got - &want).amax() < 1e-13 * (k as f64));
            }
        }
    }

    #[test]
    fn inverses_are_inverses_on_both_sides_of_the_blocking_order() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for n in [1usize, 5, 47, 48, 90] {
            let a = random(n, n, &mut rng) + DMatrix::identity(n, n) * 3.0;
            let mut inv = a.as_slice().to_vec();
            let log_det = Inverter::new(n).invert(&mut inv).unwrap();
            let inv = DMatrix::from_vec(n, n, inv);
            assert!((&a * inv - DMatrix::identity(n, n)).amax() < 1e-11);
            let det = a.clone().lu().determinant().abs();
            assert!((log_det - det.ln()).abs() < 1e-9 * det.ln().abs().max(1.0));
        }
        // The blocked path against the scalar one, on orders that end in a
        // partial panel and that need row interchanges.
        for n in [48usize, 77, 130] {
            let a = random(n, n, &mut rng);
            let mut blocked = a.as_slice().to_vec();
            let mut scalar = blocked.clone();
            let lb = Inverter::new(n).invert(&mut blocked).unwrap();
            let ls = gauss_jordan(&mut scalar, n, &mut vec![0; n], &mut vec![0.0; n]).unwrap();
            assert!((lb - ls).abs() < 1e-9 * ls.abs().max(1.0));
            let blocked = DMatrix::from_vec(n, n, blocked);
            let residual = (&a * &blocked - DMatrix::identity(n, n)).amax();
            assert!(residual < 1e-9, "n = {n}: {residual}");
            let scale = blocked.amax();
            for (x, y) in blocked.iter().zip(&scalar) {
                assert!((x - y).abs() < 1e-9 * scale);
            }
        }
        let mut singular = vec![1.0, 2.0, 2.0, 4.0];
        assert!(Inverter::new(2).invert(&mut singular).is_none());
    }

    #[test]
    fn sign_lyapunov_solves_stable_equations() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for n in [1usize, 4, 20, 60] {
            let f = stable(n, &mut rng);
            let c = random(n, n, &mut rng);
            let q = c.transpose() * c;
            let x = lyapunov_sign(&f, &q).expect("a stable F converges");
            let res = f.transpose() * &x + &x * &f + &q;
            let scale = 2.0 * (f.transpose() * &x).norm() + q.norm();
            // The iteration stops at the accuracy a Newton correction needs
            // (LYAPUNOV_SIGN_TOLERANCE squared), not at rounding level.
            assert!(
                res.norm() <= 1e-7 * scale,
                "n = {n}: {}",
                res.norm() / scale
            );
            assert_eq!(x, x.transpose());
        }
    }

    #[test]
    fn sign_lyapunov_refuses_an_unstable_matrix() {
        let f = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -2.0]);
        let q = DMatrix::identity(2, 2);
        // The iteration converges to sign(F) ≠ −I, whose Q-limit solves nothing.
        assert!(lyapunov_sign(&f, &q).is_none());
    }

    #[test]
    fn smith_solves_stable_stein_equations_and_refuses_unstable_ones() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        for n in [1usize, 6, 60] {
            let m = random(n, n, &mut rng);
            let radius = crate::linalg::eigenvalues(&m)
                .unwrap()
                .iter()
                .map(|e| e.norm())
                .fold(0.0, f64::max);
            let a = m * (0.95 / radius);
            let c = random(n, n, &mut rng);
            let q = c.transpose() * c;
            let x = stein_smith(&a, &q).expect("a Schur-stable A converges");
            let axa = a.transpose() * &x * &a;
            let res = &axa - &x + &q;
            let scale = axa.norm() + x.norm() + q.norm();
            assert!(
                res.norm() <= 1e-7 * scale,
                "n = {n}: {}",
                res.norm() / scale
            );
            assert_eq!(x, x.transpose());
        }
        let unstable = DMatrix::from_row_slice(2, 2, &[1.5, 0.0, 0.0, 0.5]);
        assert!(stein_smith(&unstable, &DMatrix::identity(2, 2)).is_none());
    }

    #[test]
    fn lu_solves_match_on_both_sides_of_the_blocking_order() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for n in [5usize, 70] {
            let w = random(n, n, &mut rng) + DMatrix::identity(n, n) * 4.0;
            let c = random(n, 3, &mut rng);
            let y = lu_solve(&w, &[&c]).unwrap().remove(0);
            assert!((&w * y - &c).amax() < 1e-12);
        }
        assert!(lu_solve(&DMatrix::zeros(60, 60), &[&DMatrix::zeros(60, 1)]).is_none());
    }

    #[test]
    fn blocked_eigenvalues_match_the_double_shift_qr() {
        use crate::riccati::schur::schur_eigenvalues;
        use num_complex::Complex64;
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let m = stable(70, &mut rng);
        let mut fast = crate::linalg::spectrum(&m).unwrap();
        let mut own = schur_eigenvalues(&m).unwrap();
        let key = |a: &Complex64, b: &Complex64| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im));
        fast.sort_by(key);
        own.sort_by(key);
        for (a, b) in fast.iter().zip(&own) {
            assert!((a - b).norm() < 1e-9 * m.norm());
        }
    }
}
