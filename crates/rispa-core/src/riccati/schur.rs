//! Real Schur forms: computing, standardizing and reordering.
//!
//! A real Schur form of a square matrix $M$ is $M = Z T Z^\mathsf{T}$ with $Z$
//! orthogonal and $T$ upper quasi-triangular: 1×1 diagonal blocks for real
//! eigenvalues and 2×2 blocks for complex pairs. Here every 2×2 block is kept
//! in *standard form* $\begin{bmatrix} p & \beta \\\\ \gamma & p \end{bmatrix}$
//! with $\beta\gamma < 0$, whose eigenvalues are $p \pm i\sqrt{-\beta\gamma}$.
//!
//! The Schur decomposition itself is nalgebra's Francis double-shift QR. The
//! reordering (moving a chosen set of eigenvalues to the top-left, as LAPACK's
//! `dtrsen` does) is written here: adjacent diagonal blocks are swapped by
//! solving a small Sylvester equation and applying the orthogonal basis of the
//! swapped invariant subspace, and every swap is checked for stability.

use nalgebra::DMatrix;
use num_complex::Complex64;

/// A real Schur decomposition $M = Z T Z^\mathsf{T}$ with standardized 2×2 blocks.
#[derive(Debug, Clone)]
pub(crate) struct RealSchur {
    /// Upper quasi-triangular factor.
    pub t: DMatrix<f64>,
    /// Orthogonal factor.
    pub z: DMatrix<f64>,
}

/// The QR iteration did not converge.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SchurNoConvergence {
    /// QR sweeps performed before giving up.
    pub iterations: usize,
}

/// A swap of two diagonal blocks was rejected because it would have been unstable
/// (the two blocks have eigenvalues too close to each other to separate reliably).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SwapRejected {
    /// Row of the first of the two blocks.
    pub position: usize,
    /// Size of the off-diagonal block after the swap, relative to the blocks' norm.
    pub relative_error: f64,
}

/// Computes a real Schur decomposition with standardized 2×2 blocks.
///
/// Householder reduction to Hessenberg form (nalgebra), then the implicit
/// double-shift QR iteration written below: small-subdiagonal deflation with the
/// Ahues–Tisseur test, a search for two consecutive small subdiagonals, and
/// exceptional shifts every ten iterations without deflation (needed for the
/// repeated eigenvalues of identical, decoupled subsystems).
pub(crate) fn real_schur(m: &DMatrix<f64>) -> Result<RealSchur, SchurNoConvergence> {
    let n = m.nrows();
    debug_assert!(m.is_square());
    if n == 0 {
        return Ok(RealSchur {
            t: DMatrix::zeros(0, 0),
            z: DMatrix::zeros(0, 0),
        });
    }
    let (mut z, mut t) = if n > 2 {
        m.clone().hessenberg().unpack()
    } else {
        (DMatrix::identity(n, n), m.clone())
    };
    for j in 0..n {
        for i in (j + 2)..n {
            t[(i, j)] = 0.0;
        }
    }
    hessenberg_qr(&mut t, &mut z)?;
    standardize_all(&mut t, &mut z);
    Ok(RealSchur { t, z })
}

/// The eigenvalues of `m` from its real Schur form, without accumulating the
/// orthogonal factor (about a third less work than [`real_schur`]).
pub(crate) fn schur_eigenvalues(m: &DMatrix<f64>) -> Result<Vec<Complex64>, SchurNoConvergence> {
    let n = m.nrows();
    if n == 0 {
        return Ok(Vec::new());
    }
    let mut t = if n > 2 {
        m.clone().hessenberg().unpack_h()
    } else {
        m.clone()
    };
    for j in 0..n {
        for i in (j + 2)..n {
            t[(i, j)] = 0.0;
        }
    }
    // An empty Z: every update of it below is a loop over zero rows.
    let mut z = DMatrix::zeros(0, n);
    hessenberg_qr(&mut t, &mut z)?;
    standardize_all(&mut t, &mut z);
    Ok(quasi_triangular_eigenvalues(&t))
}

/// A Householder reflector $I - \tau v v^\mathsf{T}$, $v = (1, v_1, v_2)$, that maps
/// `x` (length `len` ≤ 3) to $(\beta, 0, 0)$. Returns (β, τ, v₁, v₂).
fn reflector(x: [f64; 3], len: usize) -> (f64, f64, f64, f64) {
    let alpha = x[0];
    let xnorm = if len == 3 {
        x[1].hypot(x[2])
    } else {
        x[1].abs()
    };
    if xnorm == 0.0 {
        return (alpha, 0.0, 0.0, 0.0);
    }
    let beta = -alpha.hypot(xnorm).copysign(alpha);
    let tau = (beta - alpha) / beta;
    let scale = 1.0 / (alpha - beta);
    let v2 = if len == 3 { x[2] * scale } else { 0.0 };
    (beta, tau, x[1] * scale, v2)
}

/// The implicit double-shift QR iteration on an upper Hessenberg `h`,
/// accumulating the transformations into `z` and applying them to all of `h`.
#[allow(clippy::too_many_lines)] // numerical kernel: the implicit double-shift QR sweep
fn hessenberg_qr(h: &mut DMatrix<f64>, z: &mut DMatrix<f64>) -> Result<(), SchurNoConvergence> {
    let n = h.nrows();
    if n < 2 {
        return Ok(());
    }
    let ulp = f64::EPSILON;
    let safmin = f64::MIN_POSITIVE;
    let smlnum = safmin * (n as f64 / ulp);
    let itmax = 30 * n.max(10);
    let nz = z.nrows();
    let mut i = n - 1; // bottom of the active block
    let mut total = 0usize;
    // Each pass deflates at least the block at the bottom: n passes at most.
    for _ in 0..n {
        let mut l = 0usize;
        let mut converged = false;
        let mut its_since_deflation = 0usize;
        for _its in 0..=itmax {
            // Look for a single small subdiagonal entry in rows l+1..=i.
            let mut k = i;
            while k > l {
                let sub = h[(k, k - 1)].abs();
                if sub <= smlnum {
                    break;
                }
                let mut tst = h[(k - 1, k - 1)].abs() + h[(k, k)].abs();
                if tst == 0.0 {
                    if k >= l + 2 {
                        tst += h[(k - 1, k - 2)].abs();
                    }
                    if k < i {
                        tst += h[(k + 1, k)].abs();
                    }
                }
                if sub <= ulp * tst {
                    let other = h[(k - 1, k)].abs();
                    let ab = sub.max(other);
                    let ba = sub.min(other);
                    let diff = (h[(k - 1, k - 1)] - h[(k, k)]).abs();
                    let aa = h[(k, k)].abs().max(diff);
                    let bb = h[(k, k)].abs().min(diff);
                    let s = aa + ab;
                    if ba * (ab / s) <= smlnum.max(ulp * (bb * (aa / s))) {
                        break;
                    }
                }
                k -= 1;
            }
            l = k;
            if l > 0 {
                h[(l, l - 1)] = 0.0;
            }
            if l + 1 >= i {
                converged = true;
                break;
            }
            its_since_deflation += 1;
            total += 1;

            // Shifts: the eigenvalues of the trailing 2×2 block, or exceptional ones.
            let (h11, h12, h21, h22) = if its_since_deflation % 20 == 10 {
                let s = h[(l + 1, l)].abs() + h[(l + 2, l + 1)].abs();
                let h11 = 0.75 * s + h[(l, l)];
                (h11, -0.4375 * s, s, h11)
            } else if its_since_deflation.is_multiple_of(20) {
                let s = h[(i, i - 1)].abs() + h[(i - 1, i - 2)].abs();
                let h11 = 0.75 * s + h[(i, i)];
                (h11, -0.4375 * s, s, h11)
            } else {
                (h[(i - 1, i - 1)], h[(i - 1, i)], h[(i, i - 1)], h[(i, i)])
            };
            let s = h11.abs() + h12.abs() + h21.abs() + h22.abs();
            let (rt1r, rt1i, rt2r, rt2i) = if s == 0.0 {
                (0.0, 0.0, 0.0, 0.0)
            } else {
                let (a, b, c, d) = (h11 / s, h12 / s, h21 / s, h22 / s);
                let tr = 0.5 * (a + d);
                let det = (a - tr) * (d - tr) - b * c;
                let rtdisc = det.abs().sqrt();
                if det >= 0.0 {
                    (tr * s, rtdisc * s, tr * s, -rtdisc * s)
                } else {
                    // Real: use the root closer to h22 twice.
                    let r1 = tr + rtdisc;
                    let r2 = tr - rtdisc;
                    let r = if (r1 - d).abs() <= (r2 - d).abs() {
                        r1
                    } else {
                        r2
                    };
                    (r * s, 0.0, r * s, 0.0)
                }
            };

            // Look for two consecutive small subdiagonal entries, from row
            // i − 2 up to l at the most.
            let mut m = i - 2;
            let mut v = [0.0; 3];
            for start in (l..=i - 2).rev() {
                m = start;
                let mut h21s = h[(m + 1, m)];
                let s = (h[(m, m)] - rt2r).abs() + rt2i.abs() + h21s.abs();
                h21s /= s;
                v[0] = h21s * h[(m, m + 1)] + (h[(m, m)] - rt1r) * ((h[(m, m)] - rt2r) / s)
                    - rt1i * (rt2i / s);
                v[1] = h21s * (h[(m, m)] + h[(m + 1, m + 1)] - rt1r - rt2r);
                v[2] = h21s * h[(m + 2, m + 1)];
                let s = v[0].abs() + v[1].abs() + v[2].abs();
                v[0] /= s;
                v[1] /= s;
                v[2] /= s;
                if m == l {
                    break;
                }
                let h00 = h[(m, m - 1)].abs() * (v[1].abs() + v[2].abs());
                let h01 = v[0].abs()
                    * (h[(m - 1, m - 1)].abs() + h[(m, m)].abs() + h[(m + 1, m + 1)].abs());
                if h00 <= ulp * h01 {
                    break;
                }
            }

            // The double-shift QR sweep over rows m..=i.
            for k in m..i {
                let nr = 3.min(i - k + 1);
                if k > m {
                    v[0] = h[(k, k - 1)];
                    v[1] = h[(k + 1, k - 1)];
                    v[2] = if nr == 3 { h[(k + 2, k - 1)] } else { 0.0 };
                }
                let (beta, tau, v1, v2) = reflector(v, nr);
                if k > m {
                    h[(k, k - 1)] = beta;
                    h[(k + 1, k - 1)] = 0.0;
                    if k + 2 <= i {
                        h[(k + 2, k - 1)] = 0.0;
                    }
                } else if m > l {
                    h[(k, k - 1)] *= 1.0 - tau;
                }
                if tau == 0.0 {
                    continue;
                }
                if nr == 3 {
                    for j in k..n {
                        let sum = h[(k, j)] + v1 * h[(k + 1, j)] + v2 * h[(k + 2, j)];
                        h[(k, j)] -= sum * tau;
                        h[(k + 1, j)] -= sum * tau * v1;
                        h[(k + 2, j)] -= sum * tau * v2;
                    }
                    let rows = (k + 3).min(i) + 1;
                    for j in 0..rows {
                        let sum = h[(j, k)] + v1 * h[(j, k + 1)] + v2 * h[(j, k + 2)];
                        h[(j, k)] -= sum * tau;
                        h[(j, k + 1)] -= sum * tau * v1;
                        h[(j, k + 2)] -= sum * tau * v2;
                    }
                    for j in 0..nz {
                        let sum = z[(j, k)] + v1 * z[(j, k + 1)] + v2 * z[(j, k + 2)];
                        z[(j, k)] -= sum * tau;
                        z[(j, k + 1)] -= sum * tau * v1;
                        z[(j, k + 2)] -= sum * tau * v2;
                    }
                } else {
                    for j in k..n {
                        let sum = h[(k, j)] + v1 * h[(k + 1, j)];
                        h[(k, j)] -= sum * tau;
                        h[(k + 1, j)] -= sum * tau * v1;
                    }
                    for j in 0..=i {
                        let sum = h[(j, k)] + v1 * h[(j, k + 1)];
                        h[(j, k)] -= sum * tau;
                        h[(j, k + 1)] -= sum * tau * v1;
                    }
                    for j in 0..nz {
                        let sum = z[(j, k)] + v1 * z[(j, k + 1)];
                        z[(j, k)] -= sum * tau;
                        z[(j, k + 1)] -= sum * tau * v1;
                    }
                }
            }
        }
        if !converged {
            return Err(SchurNoConvergence { iterations: total });
        }
        // Rows l..=i hold a 1×1 or 2×2 block; it is standardized afterwards.
        if l < 2 {
            return Ok(());
        }
        i = l - 1;
    }
    Err(SchurNoConvergence { iterations: total })
}

/// Brings every 2×2 block of a quasi-triangular `t` into standard form and splits
/// those with real eigenvalues into two 1×1 blocks.
fn standardize_all(t: &mut DMatrix<f64>, z: &mut DMatrix<f64>) {
    let n = t.nrows();
    let mut k = 0;
    // Each pass finishes one or two rows: n passes are always enough (and a
    // defect that stops k from advancing fails the checks instead of hanging).
    for _ in 0..n {
        if k + 1 >= n {
            break;
        }
        if t[(k + 1, k)] != 0.0 {
            standardize_block(t, z, k);
            // Whether it stayed 2×2 or split, both rows are now final.
            k += 2;
        } else {
            k += 1;
        }
    }
}

/// Applies the plane rotation $R = \begin{bmatrix} c & -s \\\\ s & c \end{bmatrix}$ in the
/// coordinates `k`, `k+1`: $T \leftarrow R^\mathsf{T} T R$, $Z \leftarrow Z R$.
///
/// Only the parts of `t` that can be non-zero for a block starting at `k` are touched.
fn rotate(t: &mut DMatrix<f64>, z: &mut DMatrix<f64>, k: usize, c: f64, s: f64) {
    let n = t.nrows();
    for j in k..n {
        let x = t[(k, j)];
        let y = t[(k + 1, j)];
        t[(k, j)] = c * x + s * y;
        t[(k + 1, j)] = -s * x + c * y;
    }
    let rows = (k + 2).min(n);
    for i in 0..rows {
        let x = t[(i, k)];
        let y = t[(i, k + 1)];
        t[(i, k)] = c * x + s * y;
        t[(i, k + 1)] = -s * x + c * y;
    }
    for i in 0..z.nrows() {
        let x = z[(i, k)];
        let y = z[(i, k + 1)];
        z[(i, k)] = c * x + s * y;
        z[(i, k + 1)] = -s * x + c * y;
    }
}

/// Standardizes the 2×2 block at `k`. Returns `true` if it stays a 2×2 block
/// (complex pair), `false` if it was split into two 1×1 blocks.
pub(crate) fn standardize_block(t: &mut DMatrix<f64>, z: &mut DMatrix<f64>, k: usize) -> bool {
    let (a, b, c, d) = (t[(k, k)], t[(k, k + 1)], t[(k + 1, k)], t[(k + 1, k + 1)]);
    if c == 0.0 {
        return false;
    }
    if b == 0.0 {
        // A quarter turn swaps the diagonal and leaves the block upper triangular.
        rotate(t, z, k, 0.0, 1.0);
        t[(k + 1, k)] = 0.0;
        return false;
    }
    // Step 1: the rotation by θ makes the diagonal equal. With R as in `rotate`,
    // (RᵀMR)₁₁ − (RᵀMR)₂₂ = (a − d) cos 2θ + (b + c) sin 2θ.
    let rho = (b + c).hypot(a - d);
    if rho != 0.0 && a != d {
        let cos2 = (b + c) / rho;
        let sin2 = -(a - d) / rho;
        let (cs, sn) = if cos2 >= 0.0 {
            let cs = (0.5 * (1.0 + cos2)).sqrt();
            (cs, sin2 / (2.0 * cs))
        } else {
            let sn = (0.5 * (1.0 - cos2)).sqrt().copysign(sin2);
            (sin2 / (2.0 * sn), sn)
        };
        rotate(t, z, k, cs, sn);
    }
    let p = 0.5 * (t[(k, k)] + t[(k + 1, k + 1)]);
    let (b, c) = (t[(k, k + 1)], t[(k + 1, k)]);
    if b * c < 0.0 {
        t[(k, k)] = p;
        t[(k + 1, k + 1)] = p;
        return true;
    }
    // Real eigenvalues p ± √(bc): rotate the eigenvector of p + √(bc),
    // v = (√|b|, sign(c)·√|c|), onto the first axis.
    let v1 = b.abs().sqrt();
    let v2 = c.abs().sqrt().copysign(c);
    let norm = v1.hypot(v2);
    if norm == 0.0 {
        t[(k + 1, k)] = 0.0;
        return false;
    }
    rotate(t, z, k, v1 / norm, v2 / norm);
    t[(k + 1, k)] = 0.0;
    false
}

/// Size (1 or 2) of the diagonal block that starts at row `k`.
pub(crate) fn block_size(t: &DMatrix<f64>, k: usize) -> usize {
    if k + 1 < t.nrows() && t[(k + 1, k)] != 0.0 {
        2
    } else {
        1
    }
}

/// The starts and sizes of all diagonal blocks, top to bottom.
pub(crate) fn blocks(t: &DMatrix<f64>) -> Vec<(usize, usize)> {
    let n = t.nrows();
    let mut out = Vec::with_capacity(n);
    let mut k = 0;
    while k < n {
        let s = block_size(t, k);
        out.push((k, s));
        k += s;
    }
    out
}

/// The eigenvalue with non-negative imaginary part of the (standardized) block at `k`.
fn block_eigenvalue(t: &DMatrix<f64>, k: usize, size: usize) -> Complex64 {
    if size == 1 {
        Complex64::new(t[(k, k)], 0.0)
    } else {
        let re = 0.5 * (t[(k, k)] + t[(k + 1, k + 1)]);
        let im = (t[(k, k + 1)] * t[(k + 1, k)]).abs().sqrt();
        Complex64::new(re, im)
    }
}

/// All eigenvalues of a standardized quasi-triangular matrix, in diagonal order
/// (each complex pair as $p + i\omega$, then $p - i\omega$).
pub(crate) fn quasi_triangular_eigenvalues(t: &DMatrix<f64>) -> Vec<Complex64> {
    let mut out = Vec::with_capacity(t.nrows());
    for (k, size) in blocks(t) {
        let e = block_eigenvalue(t, k, size);
        out.push(e);
        if size == 2 {
            out.push(e.conj());
        }
    }
    out
}

/// Solves the tiny linear system `m x = rhs` (size ≤ 4) by Gaussian elimination
/// with complete pivoting. Pivots smaller than `floor` are replaced by `floor`
/// (keeping their sign). Returns the smallest pivot magnitude seen before that.
pub(crate) fn solve_tiny(m: &mut [[f64; 4]; 4], rhs: &mut [f64; 4], n: usize, floor: f64) -> f64 {
    let mut col_perm = [0usize, 1, 2, 3];
    let mut min_pivot = f64::INFINITY;
    for k in 0..n {
        // Complete pivoting: the largest remaining entry.
        let (mut pi, mut pj, mut best) = (k, k, -1.0);
        for i in k..n {
            for j in k..n {
                let v = m[i][j].abs();
                if v > best {
                    best = v;
                    pi = i;
                    pj = j;
                }
            }
        }
        m.swap(k, pi);
        rhs.swap(k, pi);
        if pj != k {
            for row in m.iter_mut().take(n) {
                row.swap(k, pj);
            }
            col_perm.swap(k, pj);
        }
        min_pivot = min_pivot.min(best);
        if m[k][k].abs() < floor {
            m[k][k] = if m[k][k] < 0.0 { -floor } else { floor };
        }
        for i in (k + 1)..n {
            let f = m[i][k] / m[k][k];
            if f != 0.0 {
                for j in k..n {
                    m[i][j] -= f * m[k][j];
                }
                rhs[i] -= f * rhs[k];
            }
        }
    }
    let mut x = [0.0; 4];
    for k in (0..n).rev() {
        let mut s = rhs[k];
        for j in (k + 1)..n {
            s -= m[k][j] * x[j];
        }
        x[k] = s / m[k][k];
    }
    for k in 0..n {
        rhs[col_perm[k]] = x[k];
    }
    min_pivot
}

/// Swaps the adjacent diagonal blocks of sizes `p` (at row `j`) and `q` (at `j + p`).
///
/// The invariant subspace of the lower block is $[X; I]$ with
/// $T_{11} X - X T_{22} = -T_{12}$; its orthonormal completion $Q$ (from a QR
/// factorization) moves the lower block's eigenvalues to the top:
/// $T \leftarrow Q^\mathsf{T} T Q$, $Z \leftarrow Z Q$. The swap is rejected,
/// leaving `t` and `z` untouched, if the new subdiagonal block is not negligible.
#[allow(clippy::too_many_lines)] // numerical kernel: a Schur reordering step (Bai–Demmel block swap)
pub(crate) fn swap_blocks(
    t: &mut DMatrix<f64>,
    z: &mut DMatrix<f64>,
    j: usize,
    p: usize,
    q: usize,
) -> Result<(), SwapRejected> {
    let n = t.nrows();
    let k = p + q;
    let d = t.view((j, j), (k, k)).clone_owned();
    let dnorm = d.amax();
    if dnorm == 0.0 {
        return Ok(());
    }
    // Kronecker form of T11 X − X T22 = −T12, X is p×q, vec(X) column-major.
    let mut m = [[0.0; 4]; 4];
    let mut rhs = [0.0; 4];
    for c in 0..q {
        for r in 0..p {
            let row = c * p + r;
            rhs[row] = -d[(r, p + c)];
            for c2 in 0..q {
                for r2 in 0..p {
                    let col = c2 * p + r2;
                    let mut v = 0.0;
                    if c == c2 {
                        v += d[(r, r2)];
                    }
                    if r == r2 {
                        v -= d[(p + c2, p + c)];
                    }
                    m[row][col] = v;
                }
            }
        }
    }
    solve_tiny(&mut m, &mut rhs, p * q, f64::EPSILON * dnorm);
    // W = [X; I_q] (k × q); QR of [W, I_k] gives a full k×k orthogonal Q whose
    // first q columns span W.
    let mut w = DMatrix::<f64>::zeros(k, q + k);
    for c in 0..q {
        for r in 0..p {
            w[(r, c)] = rhs[c * p + r];
        }
        w[(p + c, c)] = 1.0;
    }
    for i in 0..k {
        w[(i, q + i)] = 1.0;
    }
    let qm = w.qr().q();
    // Check on the block first.
    let dn = qm.transpose() * &d * &qm;
    let mut err: f64 = 0.0;
    for r in q..k {
        for c in 0..q {
            err = err.max(dn[(r, c)].abs());
        }
    }
    let tol = 100.0 * f64::EPSILON * dnorm;
    if !(err <= tol) {
        return Err(SwapRejected {
            position: j,
            relative_error: err / dnorm,
        });
    }
    // Apply to the rows j..j+k (columns j..n), then the columns (rows 0..j+k), then Z.
    let rows = t.view((j, j), (k, n - j)).clone_owned();
    t.view_mut((j, j), (k, n - j))
        .gemm(1.0, &qm.transpose(), &rows, 0.0);
    let cols = t.view((0, j), (j + k, k)).clone_owned();
    t.view_mut((0, j), (j + k, k)).gemm(1.0, &cols, &qm, 0.0);
    let zcols = z.view((0, j), (z.nrows(), k)).clone_owned();
    z.view_mut((0, j), (z.nrows(), k))
        .gemm(1.0, &zcols, &qm, 0.0);
    for r in q..k {
        for c in 0..q {
            t[(j + r, j + c)] = 0.0;
        }
    }
    // The new 2×2 blocks are generally not in standard form.
    if q == 2 {
        standardize_block(t, z, j);
    }
    if p == 2 {
        standardize_block(t, z, j + q);
    }
    Ok(())
}

/// Reorders a standardized real Schur form so that the eigenvalues for which
/// `select` is true come first. Returns how many eigenvalues were selected.
///
/// Blocks move up one swap at a time, like LAPACK's `dtrexc`/`dtrsen`. A 2×2 block
/// whose eigenvalues become real during a swap splits, and its parts are moved
/// independently.
pub(crate) fn reorder(
    s: &mut RealSchur,
    select: impl Fn(Complex64) -> bool,
) -> Result<usize, SwapRejected> {
    let n = s.t.nrows();
    let mut ks = 0; // rows 0..ks hold only selected blocks
                    // Every pass puts at least one more selected block in place, so n passes
                    // are enough; one more means no progress, reported as a rejected swap.
    for _ in 0..=n {
        // Skip selected blocks already in place, then find the next selected block.
        let mut pos = ks;
        let mut found = None;
        while pos < n {
            let size = block_size(&s.t, pos);
            if select(block_eigenvalue(&s.t, pos, size)) {
                if pos == ks {
                    ks += size;
                } else {
                    found = Some((pos, size));
                    break;
                }
            }
            pos += size;
        }
        let Some((mut here, mut size)) = found else {
            return Ok(ks);
        };
        while here > ks {
            let prev = if here >= 2 && s.t[(here - 1, here - 2)] != 0.0 {
                here - 2
            } else {
                here - 1
            };
            swap_blocks(&mut s.t, &mut s.z, prev, here - prev, size)?;
            here = prev;
            // A 2×2 block may have split into two 1×1 blocks: keep moving the first.
            size = block_size(&s.t, here);
        }
        ks = here + size;
    }
    Err(SwapRejected {
        position: ks,
        relative_error: f64::INFINITY,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random(n: usize, seed: u64) -> DMatrix<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0))
    }

    fn check_decomposition(m: &DMatrix<f64>, s: &RealSchur) {
        let n = m.nrows();
        let back = &s.z * &s.t * s.z.transpose();
        let err = (&back - m).norm() / m.norm().max(1.0);
        assert!(err < 1e-13, "reconstruction error {err}");
        let orth = (s.z.transpose() * &s.z - DMatrix::identity(n, n)).norm();
        assert!(orth < 1e-13, "orthogonality error {orth}");
        // Quasi-triangular with standardized blocks.
        for j in 0..n {
            for i in (j + 2)..n {
                assert_eq!(s.t[(i, j)], 0.0);
            }
        }
        for (k, size) in blocks(&s.t) {
            if size == 2 {
                assert_eq!(s.t[(k, k)], s.t[(k + 1, k + 1)]);
                assert!(s.t[(k, k + 1)] * s.t[(k + 1, k)] < 0.0);
                if k + 2 < n {
                    assert_eq!(s.t[(k + 2, k + 1)], 0.0);
                }
            }
        }
    }

    /// Pivots below the floor are raised to it with their sign, so that a
    /// (nearly) singular swap equation gives a bounded answer (as LAPACK's
    /// `dlasy2` does) and the caller sees the smallest pivot to judge it by.
    #[test]
    fn tiny_pivots_are_raised_to_the_floor() {
        let floor = 1e-10;
        for pivot in [1e-30, -1e-30, 0.0, 1e-11] {
            let mut m = [[0.0; 4]; 4];
            m[0][0] = 2.0;
            m[0][1] = 1.0;
            m[1][1] = pivot;
            let mut rhs = [3.0, 1.0, 0.0, 0.0];
            let smallest = solve_tiny(&mut m, &mut rhs, 2, floor);
            assert_eq!(smallest, pivot.abs(), "pivot {pivot:e}");
            let raised = if pivot < 0.0 { -floor } else { floor };
            let x1 = 1.0 / raised;
            assert!(
                (rhs[1] - x1).abs() <= 1e-15 * x1.abs(),
                "pivot {pivot:e}: {rhs:?}"
            );
            assert!(
                (rhs[0] - (3.0 - x1) / 2.0).abs() <= 1e-15 * x1.abs(),
                "{rhs:?}"
            );
        }
        // A pivot at or above the floor is used as it is.
        let mut m = [[0.0; 4]; 4];
        m[0][0] = 4.0;
        m[1][1] = 1e-10;
        let mut rhs = [2.0, 1.0, 0.0, 0.0];
        assert_eq!(solve_tiny(&mut m, &mut rhs, 2, floor), 1e-10);
        assert_eq!(rhs[..2], [0.5, 1e10]);
    }

    #[test]
    fn standardized_schur_reconstructs() {
        for seed in 0..20 {
            let m = random(9, seed);
            let s = real_schur(&m).unwrap();
            check_decomposition(&m, &s);
        }
    }

    /// The QR iteration's special paths: a cyclic permutation (on which
    /// Francis shifts stall, so the exceptional shifts must break the
    /// symmetry), zero diagonals (the deflation test's fallback sums), a
    /// graded matrix and one that is already triangular.
    #[test]
    fn the_qr_iteration_handles_stalls_zeros_and_grading() {
        let spectrum = |s: &RealSchur| {
            let mut e: Vec<(f64, f64)> = quasi_triangular_eigenvalues(&s.t)
                .iter()
                .map(|e| (e.re, e.im))
                .collect();
            e.sort_by(|a, b| a.partial_cmp(b).unwrap());
            e
        };
        let same = |got: &[(f64, f64)], want: &mut Vec<(f64, f64)>, tol: f64| {
            want.sort_by(|a, b| a.partial_cmp(b).unwrap());
            got.len() == want.len()
                && got
                    .iter()
                    .zip(want.iter())
                    .all(|(g, w)| (g.0 - w.0).abs() < tol && (g.1 - w.1).abs() < tol)
        };
        for n in [3, 4, 6, 7] {
            // The cyclic shift: its eigenvalues are the n-th roots of unity.
            let p = DMatrix::from_fn(n, n, |i, j| if (i + 1) % n == j { 1.0 } else { 0.0 });
            let s = real_schur(&p).unwrap_or_else(|_| panic!("cyclic shift of order {n}"));
            check_decomposition(&p, &s);
            let mut roots: Vec<(f64, f64)> = (0..n)
                .map(|k| {
                    let t = std::f64::consts::TAU * k as f64 / n as f64;
                    (t.cos(), t.sin())
                })
                .collect();
            assert!(
                same(&spectrum(&s), &mut roots, 1e-12),
                "order {n}: {:?}",
                spectrum(&s)
            );
        }
        // Zero diagonal: rotations by 1, 2 and 3 on the block diagonal,
        // coupled above it.
        let mut m = DMatrix::zeros(6, 6);
        for (k, w) in [1.0, 2.0, 3.0].into_iter().enumerate() {
            m[(2 * k, 2 * k + 1)] = w;
            m[(2 * k + 1, 2 * k)] = -w;
        }
        m[(0, 3)] = 1.0;
        m[(2, 5)] = 1.0;
        let s = real_schur(&m).unwrap();
        check_decomposition(&m, &s);
        let mut want = vec![
            (0.0, 1.0),
            (0.0, -1.0),
            (0.0, 2.0),
            (0.0, -2.0),
            (0.0, 3.0),
            (0.0, -3.0),
        ];
        assert!(same(&spectrum(&s), &mut want, 1e-12), "{:?}", spectrum(&s));
        // Graded: entries from 1 down to 1e-12 along the diagonal, eigenvalues
        // close to the diagonal (a triangular matrix plus small coupling).
        let g = DMatrix::from_fn(8, 8, |i, j| {
            let scale = 10f64.powi(-(i.max(j) as i32) * 3 / 2);
            if i == j {
                scale
            } else if i < j {
                0.5 * scale
            } else {
                1e-3 * scale
            }
        });
        let s = real_schur(&g).unwrap();
        check_decomposition(&g, &s);
        // Triangular already: nothing to do but return it, Z = I.
        let u = DMatrix::from_fn(5, 5, |i, j| if i <= j { 1.0 + (i + j) as f64 } else { 0.0 });
        let s = real_schur(&u).unwrap();
        check_decomposition(&u, &s);
        let mut diag: Vec<(f64, f64)> = (0..5).map(|i| (u[(i, i)], 0.0)).collect();
        assert!(same(&spectrum(&s), &mut diag, 1e-13));
    }

    #[test]
    fn standardize_block_handles_all_shapes() {
        for &(a, b, c, d) in &[
            (1.0, 2.0, -3.0, 4.0),
            (1.0, 2.0, 3.0, 4.0),
            (1.0, 0.0, 3.0, 4.0),
            (2.0, 1.0, -1.0, 2.0),
            (0.0, 1.0, 1e-300, 0.0),
            (5.0, -1.0, 1.0, -5.0),
        ] {
            let m = DMatrix::from_row_slice(2, 2, &[a, b, c, d]);
            let mut t = m.clone();
            let mut z = DMatrix::identity(2, 2);
            let stays = standardize_block(&mut t, &mut z, 0);
            let back = &z * &t * z.transpose();
            assert!((&back - &m).norm() < 1e-14 * m.norm(), "{a} {b} {c} {d}");
            let disc = 0.25 * (a - d) * (a - d) + b * c;
            assert_eq!(stays, disc < 0.0, "{a} {b} {c} {d}");
            if !stays {
                assert_eq!(t[(1, 0)], 0.0);
            }
        }
    }

    #[test]
    fn reordering_moves_the_stable_eigenvalues_first() {
        for seed in 0..30 {
            let n = 12;
            let m = random(n, 100 + seed);
            let mut s = real_schur(&m).unwrap();
            let before = quasi_triangular_eigenvalues(&s.t);
            let stable = before.iter().filter(|e| e.re < 0.0).count();
            let k = reorder(&mut s, |e| e.re < 0.0).unwrap();
            assert_eq!(k, stable);
            check_decomposition(&m, &s);
            let after = quasi_triangular_eigenvalues(&s.t);
            for (i, e) in after.iter().enumerate() {
                assert_eq!(e.re < 0.0, i < k, "seed {seed}: {after:?}");
            }
            // Same spectrum.
            let mut b: Vec<_> = before.iter().map(|e| (e.re, e.im)).collect();
            let mut a: Vec<_> = after.iter().map(|e| (e.re, e.im)).collect();
            b.sort_by(|x, y| x.partial_cmp(y).unwrap());
            a.sort_by(|x, y| x.partial_cmp(y).unwrap());
            for (x, y) in a.iter().zip(&b) {
                assert!((x.0 - y.0).abs() < 1e-10 && (x.1 - y.1).abs() < 1e-10);
            }
        }
    }

    #[test]
    fn tiny_solver_matches_a_known_system() {
        let mut m = [[0.0; 4]; 4];
        let a = [[4.0, 1.0, 0.0], [1.0, 3.0, 1.0], [0.0, 1.0, 2.0]];
        for i in 0..3 {
            m[i][..3].copy_from_slice(&a[i]);
        }
        let x = [1.0, -2.0, 3.0];
        let mut rhs = [0.0; 4];
        for i in 0..3 {
            rhs[i] = (0..3).map(|j| a[i][j] * x[j]).sum();
        }
        solve_tiny(&mut m, &mut rhs, 3, 0.0);
        for i in 0..3 {
            assert!((rhs[i] - x[i]).abs() < 1e-14);
        }
    }
}
