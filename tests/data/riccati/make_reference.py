#!/usr/bin/env python3
"""Writes the CARE/DARE reference problems of rispa's tests (care_reference.json,
dare_reference.json) with SciPy's solutions and residuals.

    python3 tests/data/riccati/make_reference.py   # needs numpy and scipy

Problems
--------
SciPy's own test cases (``scipy/linalg/tests/test_solvers.py``), re-created here
from their published definitions:

* ``scipy-care-00`` … ``-19``: the twenty CAREX examples SciPy runs (Benner,
  Laub, Mehrmann, "A collection of benchmark examples for the numerical
  solution of algebraic Riccati equations I: continuous-time case", SPC 95_23,
  1995), with the parameters SciPy uses. Examples 6 (Davison/Gesing J-100 jet
  engine) and 20 (Lang/Penzl rotating axle) are defined by data: the
  collection's data files, as SLICOT distributes them
  (``benchmark_data/BB01106.dat``, ``BB01404.dat``; BSD-3-Clause), are kept
  beside this script as ``carex_1_6.dat`` and ``carex_4_4.dat`` and assembled
  as the collection's ``carex.m`` does. Examples 15, 18 and 19 are built from
  their formulas with the default parameters.
* ``scipy-dare-00`` … ``-18``: SciPy's DARE cases (three complex ones, gh-2251,
  and the DAREX examples 1-15 of SPC 95_23 part II as SciPy gives them).
* ``scipy-gcare-0/1``, ``scipy-gdare-0/1`` (generalized, with E and S),
  ``scipy-gh23336-*`` (S without E) and ``scipy-infeasible`` (a CARE with no
  stabilizing solution, from arXiv:1505.04861). SciPy's third generalized DARE
  case is user-reported data in a binary file with no published definition;
  it is left out.

rispa's own problems: the paper's ring of identical SPAs (n-fold repeated
eigenvalues), badly scaled weights, lightly damped modes near the axis,
seeded random systems, their DAREs by exact zero-order hold, and problems
with no stabilizing solution, listed with the error rispa must raise.

Records
-------
``a``, ``b``, ``q``, ``r`` and optional ``s``, ``e``: a list of rows, or
``{"re": rows, "im": rows}`` for complex data, or ``{"shape": [r, c],
"entries": [[i, j, v], ...]}`` (sparse) for the large examples.
``scipy_x``/``scipy_residual``: SciPy's solution (omitted above 100 states)
and its relative residual; ``scipy_error`` if SciPy raised; ``scipy_xfail``:
the reason SciPy's own test marks the case a known failure. ``x_condition``: κ
such that the relative error of an X is at most about κ times its relative
residual (from the closed loop's Lyapunov operator, estimated by the power
method); the tests compare rispa's X with SciPy's where κ·ε is small. ``expect_error``: the
rispa error variant for a problem with no stabilizing solution.

The residual is the one on rispa's ``RiccatiSolution::relative_residual``,
for the generalized and complex equations:

CARE  ‖AᴴXE + EᴴXA − (EᴴXB + S)R⁻¹(BᴴXE + Sᴴ) + Q‖ / (‖Q‖ + 2‖AᴴXE‖ + ‖(EᴴXB + S)R⁻¹(BᴴXE + Sᴴ)‖)
DARE  ‖AᴴXA − EᴴXE − (AᴴXB + S)(R + BᴴXB)⁻¹(BᴴXA + Sᴴ) + Q‖
      / (‖Q‖ + ‖AᴴXA‖ + ‖EᴴXE‖ + ‖(AᴴXB + S)(R + BᴴXB)⁻¹(BᴴXA + Sᴴ)‖)
"""

import json
import sys
from pathlib import Path

import numpy as np
import scipy
import scipy.linalg as sla

HERE = Path(__file__).resolve().parent

#: Above this many states, SciPy's X is not stored (the files stay small).
STORE_X_UP_TO = 100


def parts(a, b, q, r, s, e):
    n, m = b.shape
    s = np.zeros((n, m)) if s is None else s
    e = np.eye(n) if e is None else e
    return a, b, q, r, s, e


def care_residual(a, b, q, r, x, s=None, e=None):
    a, b, q, r, s, e = parts(a, b, q, r, s, e)
    axe = a.conj().T @ x @ e
    f = e.conj().T @ x @ b + s
    quad = f @ np.linalg.solve(r, f.conj().T)
    res = axe + axe.conj().T - quad + q
    denom = np.linalg.norm(q) + 2 * np.linalg.norm(axe) + np.linalg.norm(quad)
    return float(np.linalg.norm(res) / denom)


def dare_residual(a, b, q, r, x, s=None, e=None):
    a, b, q, r, s, e = parts(a, b, q, r, s, e)
    axa = a.conj().T @ x @ a
    exe = e.conj().T @ x @ e
    f = a.conj().T @ x @ b + s
    quad = f @ np.linalg.solve(r + b.conj().T @ x @ b, f.conj().T)
    res = axa - exe - quad + q
    denom = np.linalg.norm(q) + np.linalg.norm(axa) + np.linalg.norm(exe) + np.linalg.norm(quad)
    return float(np.linalg.norm(res) / denom)


def condition(kind, a, b, q, r, x, s=None, e=None, steps=12):
    """κ with relative forward error ≲ κ · relative residual: ‖Ω⁻¹‖ times the
    residual's denominator over ‖X‖, where Ω(Δ) = AcᴴΔ + ΔAc (CARE) or
    AcᴴΔAc − Δ (DARE) is the closed loop's Lyapunov operator of the reduced
    (E⁻¹A, E⁻¹B) equation, ‖Ω⁻¹‖ by a few steps of the power method on Ω⁻ᴴΩ⁻¹."""
    n, m = b.shape
    if e is not None:
        a, b = np.linalg.solve(e, a), np.linalg.solve(e, b)
        xr = e.conj().T @ x @ e
    else:
        xr = x
    s0 = np.zeros((n, m)) if s is None else s
    if kind == "care":
        k = np.linalg.solve(r, b.conj().T @ xr + s0.conj().T)
        ac = a - b @ k

        def inv(m_, adjoint=False):
            f = ac if adjoint else ac.conj().T
            return sla.solve_continuous_lyapunov(f, m_)

        axe = a.conj().T @ xr
        f_ = xr @ b + s0
        denom = np.linalg.norm(q) + 2 * np.linalg.norm(axe) + np.linalg.norm(f_ @ np.linalg.solve(r, f_.conj().T))
    else:
        k = np.linalg.solve(r + b.conj().T @ xr @ b, b.conj().T @ xr @ a + s0.conj().T)
        ac = a - b @ k

        def inv(m_, adjoint=False):
            f = ac.conj().T if adjoint else ac
            return -sla.solve_discrete_lyapunov(f.conj().T, m_)

        axa = a.conj().T @ xr @ a
        f_ = a.conj().T @ xr @ b + s0
        quad = f_ @ np.linalg.solve(r + b.conj().T @ xr @ b, f_.conj().T)
        denom = np.linalg.norm(q) + np.linalg.norm(axa) + np.linalg.norm(xr) + np.linalg.norm(quad)
    rng = np.random.default_rng(0)
    v = rng.standard_normal((n, n))
    v = v + v.T
    v /= np.linalg.norm(v)
    norm = 0.0
    try:
        for _ in range(steps):
            w = inv(v)
            norm = np.linalg.norm(w)
            if not np.isfinite(norm) or norm == 0:
                return None
            u = inv(w / norm, adjoint=True)
            v = u / np.linalg.norm(u)
    except (np.linalg.LinAlgError, ValueError):
        return None
    kappa = norm * denom / max(np.linalg.norm(xr), 1e-300)
    return float(kappa) if np.isfinite(kappa) else None


def read_fortran(path):
    return np.array([float(v.replace("D", "e")) for v in Path(path).read_text().split()])


# ---------------------------------------------------------------- CAREX ----


def carex_6():
    """Davison/Gesing 1978, J-100 jet engine: A (30×30), B (30×3), C (5×30) row by row."""
    v = read_fortran(HERE / "carex_1_6.dat")
    n, m, p = 30, 3, 5
    a = v[: n * n].reshape(n, n)
    b = v[n * n : n * n + n * m].reshape(n, m)
    c = v[n * n + n * m :].reshape(p, n)
    return a, b, c.T @ c, np.eye(m)


def carex_15(l=20):
    """Laub 1979, Ex. 4: a string of l high-speed vehicles (n = 2l − 1)."""
    n = 2 * l - 1
    a = np.zeros((n, n))
    b = np.zeros((n, l))
    c = np.zeros((l - 1, n))
    for i in range(1, l):
        j, k = 2 * i, 2 * i - 1  # 1-based, as in the collection
        a[k - 1, k - 1] = -1
        a[j - 1, k - 1] = 1
        a[j - 1, j] = -1
        b[k - 1, i - 1] = 1
        c[i - 1, j - 1] = 1
    a[n - 1, n - 1] = -1
    b[n - 1, l - 1] = 1
    return a, b, 10 * c.T @ c, np.eye(l)


def carex_18(n=100, alpha=0.01, beta=1.0, gamma=1.0, b_int=(0.2, 0.3), c_int=(0.2, 0.3)):
    """Rosen/Wang 1992: LQ control of 1-D heat flow, linear finite elements."""
    ones = np.ones(n - 1)
    gram = (np.diag(ones, -1) + 4 * np.eye(n) + np.diag(ones, 1)) / (6 * (n + 1))
    stiff = alpha * (n + 1) * (np.diag(ones, -1) - 2 * np.eye(n) + np.diag(ones, 1))
    a = np.linalg.solve(gram, stiff)

    def hat_integral(i, lo, hi):
        # ∫ of the i-th hat function (1-based, peak at i/(n+1)) over [lo, hi].
        x1, x2 = max((i - 1) / (n + 1), lo), min((i + 1) / (n + 1), hi)
        if x1 >= x2:
            return 0.0
        v = x2 - x1
        t = min(x2, i / (n + 1))
        if x1 < t:
            v += (n + 1) * (t * t - x1 * x1) / 2 + i * (x1 - t)
        t = max(x1, i / (n + 1))
        if t < x2:
            v -= (n + 1) * (x2 * x2 - t * t) / 2 + i * (t - x2)
        return v

    bb = np.array([beta * hat_integral(i, *b_int) for i in range(1, n + 1)])
    cc = np.array([[gamma * hat_integral(i, *c_int) for i in range(1, n + 1)]])
    b = np.linalg.solve(gram, bb).reshape(n, 1)
    return a, b, cc.T @ cc, np.eye(1)


def carex_19(l=30, mu=4.0, delta=4.0, kappa=1.0):
    """Hench et al. 1995: l coupled springs, dashpots and masses (n = 2l)."""
    n = 2 * l
    t = np.r_[1.0, 2.0 * np.ones(l - 2), 1.0]
    k = np.diag(t) - np.diag(np.ones(l - 1), 1) - np.diag(np.ones(l - 1), -1)
    a = np.block([[np.zeros((l, l)), np.eye(l)], [-kappa * k / mu, -delta / mu * np.eye(l)]])
    b = np.zeros((n, 2))
    b[l, 0] = 1 / mu
    b[n - 1, 1] = -1 / mu
    return a, b, np.eye(n), np.eye(2)


def carex_20():
    """Lang/Penzl 1994: a rotating axle with l = 211 masses (n = 2l − 1 = 421)."""
    v = read_fortran(HERE / "carex_4_4.dat")
    l = (len(v) + 2) // 4
    mu, delta, gamma, kappa = v[:l], v[l : 2 * l], v[2 * l : 3 * l - 1], v[3 * l - 1 :]
    n = 2 * l - 1
    a = np.zeros((n, n))
    t1, t2 = gamma / mu[: l - 1], gamma / mu[1:]
    a[0, 1] = -t1[0]
    a[1:l, 1:l] = -(np.diag(t1 + t2) - np.diag(t1[1 : l - 1], 1) - np.diag(t2[: l - 2], -1))
    d = delta / mu
    a[:l, :l] -= np.diag(d)
    a[1:l, 0] = d[1:l] - d[: l - 1]
    for i in range(2, l):  # 1-based column i, as in the collection
        a[i:l, i - 1] += d[i - 1 : l - 1] - d[i:l]
    k1, k2 = kappa / mu[: l - 1], kappa / mu[1:]
    a[0, l] = -k1[0]
    a[1:l, l:n] = -(np.diag(k1 + k2) - np.diag(k1[1 : l - 1], 1) - np.diag(k2[: l - 2], -1))
    a[l:n, :] = np.hstack([np.zeros((l - 1, 1)), np.eye(l - 1), np.zeros((l - 1, l - 1))])
    inv_mu = 1 / mu
    b = np.vstack([np.diag(np.r_[inv_mu[0], -inv_mu[1:]]) + np.diag(inv_mu[: l - 1], -1), np.zeros((l - 1, l))])
    c = np.hstack([np.diag(np.r_[1.0, gamma]), np.vstack([np.zeros((1, l - 1)), np.diag(kappa)])])
    w = np.sqrt(np.diag(c[:, :l]) ** 2 + np.r_[0.0, np.diag(c[1:, l:])] ** 2)
    qc = c / w[:, None]
    return a, b, qc.T @ qc, np.eye(l)


def scipy_care_cases():
    """SciPy's CARE cases: (name, origin, A, B, Q, R, SciPy's known-failure reason)."""
    v = np.array([[1.0, -2, -2], [-2, 1, -2], [-2, -2, 1]])
    cases = [
        ("carex #1 (Laub 1979, Ex. 1)", np.diag([1.0], 1), [[0], [1]], np.diag([1.0, 2.0]), 1, None),
        ("carex #2 (Laub 1979, Ex. 2)", [[4, 3], [-4.5, -3.5]], [[1], [-1]], [[9, 6], [6, 4.0]], 1, None),
        (
            "carex #3 (Beale/Shafai 1989, L-1011 aircraft; Q indefinite)",
            [[0, 1, 0, 0], [0, -1.89, 0.39, -5.53], [0, -0.034, -2.98, 2.43], [0.034, -0.0011, -0.99, -0.21]],
            [[0, 0], [0.36, -1.6], [-0.95, -0.032], [0.03, 0]],
            [
                [2.313, 2.727, 0.688, 0.023],
                [2.727, 4.271, 1.148, 0.323],
                [0.688, 1.148, 0.313, 0.102],
                [0.023, 0.323, 0.102, 0.083],
            ],
            np.eye(2),
            None,
        ),
        (
            "carex #4 (Bhattacharyya et al. 1983, distillation column; Q indefinite)",
            [
                [-0.991, 0.529, 0, 0, 0, 0, 0, 0],
                [0.522, -1.051, 0.596, 0, 0, 0, 0, 0],
                [0, 0.522, -1.118, 0.596, 0, 0, 0, 0],
                [0, 0, 0.522, -1.548, 0.718, 0, 0, 0],
                [0, 0, 0, 0.922, -1.64, 0.799, 0, 0],
                [0, 0, 0, 0, 0.922, -1.721, 0.901, 0],
                [0, 0, 0, 0, 0, 0.922, -1.823, 1.021],
                [0, 0, 0, 0, 0, 0, 0.922, -1.943],
            ],
            np.array(
                [[3.84, 4.00, 37.60, 3.08, 2.36, 2.88, 3.08, 3.00], [-2.88, -3.04, -2.80, -2.32, -3.32, -3.82, -4.12, -3.96]]
            ).T
            * 0.001,
            np.block(
                [
                    [np.eye(4), np.array([[0.5, 0, 0, 0.1], [0.1, 0, 0, 0], [0, 0.5, 0, 0], [0, 0, 0, 0]])],
                    [np.array([[0.5, 0, 0, 0.1], [0.1, 0, 0, 0], [0, 0.5, 0, 0], [0, 0, 0, 0]]).T, 0.1 * np.eye(4)],
                ]
            ),
            np.eye(2),
            None,
        ),
        (
            "carex #5 (Patnaik et al. 1980, tubular ammonia reactor)",
            [
                [-4.019, 5.120, 0, 0, -2.082, 0, 0, 0, 0.870],
                [-0.346, 0.986, 0, 0, -2.340, 0, 0, 0, 0.970],
                [-7.909, 15.407, -4.069, 0, -6.450, 0, 0, 0, 2.680],
                [-21.816, 35.606, -0.339, -3.870, -17.800, 0, 0, 0, 7.390],
                [-60.196, 98.188, -7.907, 0.340, -53.008, 0, 0, 0, 20.400],
                [0, 0, 0, 0, 94.000, -147.200, 0, 53.200, 0],
                [0, 0, 0, 0, 0, 94.000, -147.200, 0, 0],
                [0, 0, 0, 0, 0, 12.800, 0, -31.600, 0],
                [0, 0, 0, 0, 12.800, 0, 0, 18.800, -31.600],
            ],
            np.array(
                [[0.010, 0.003, 0.009, 0.024, 0.068, 0, 0, 0, 0], [-0.011, -0.021, -0.059, -0.162, -0.445, 0, 0, 0, 0], [-0.151, 0, 0, 0, 0, 0, 0, 0, 0]]
            ).T,
            np.eye(9),
            np.eye(3),
            None,
        ),
        ("carex #6 (Davison/Gesing 1978, J-100 jet engine)", *carex_6(), None),
        ("carex #7 (Arnold/Laub 1984, Ex. 1, eps = 1e-6)", [[1, 0], [0, -2.0]], [[1e-6], [0]], np.ones((2, 2)), 1.0, "Bad residual accuracy"),
        (
            "carex #8 (Arnold/Laub 1984, Ex. 3: R nearly singular, eps = 1e-6)",
            sla.block_diag(-0.1, -0.02),
            [[0.100, 0.000], [0.001, 0.010]],
            [[100, 1000], [1000, 10000]],
            np.ones((2, 2)) + sla.block_diag(1e-6, 0),
            None,
        ),
        ("carex #9 (Kenney/Laub/Wette 1989, Ex. 2, eps = 1e6)", [[0, 1e6], [0, 0]], [[0], [1.0]], np.eye(2), 1.0, None),
        ("carex #10 (Bai/Qian 1994, eps = 1e-7; SciPy's Q = I)", [[1.0000001, 1], [1.0, 1.0000001]], np.eye(2), np.eye(2), np.eye(2), None),
        ("carex #11 (Laub 1992, H-infinity; Q indefinite)", [[3, 1.0], [4, 2]], [[1], [1]], [[-11, -5], [-5, -2.0]], 1.0, None),
        (
            "carex #12 (Petkov et al. 1987, eps = 1e6)",
            np.array([[7e6, 2e6, -0.0], [2e6, 6e6, -2e6], [0.0, -2e6, 5e6]]) / 3,
            np.eye(3),
            v @ np.diag([1e-6, 1, 1e6]) @ v / 9,
            np.eye(3) * 1e6,
            "Bad Residual Accuracy",
        ),
        (
            "carex #13 (Chow/Kokotovic 1976, magnetic tape, eps = 1e-6)",
            [[0, 0.4, 0, 0], [0, 0, 0.345, 0], [0, -0.524e6, -0.465e6, 0.262e6], [0, 0, 0, -1e6]],
            [[0], [0], [0], [1e6]],
            np.diag([1.0, 0, 1, 0]),
            1.0,
            None,
        ),
        (
            "carex #14 (Arnold/Laub 1984, Ex. 2, eps = 1e-6)",
            [[-1e-6, 1, 0, 0], [-1, -1e-6, 0, 0], [0, 0, 1e-6, 1], [0, 0, -1, 1e-6]],
            np.ones((4, 1)),
            np.ones((4, 4)),
            1.0,
            None,
        ),
        ("carex #15 (Laub 1979, Ex. 4, l = 20)", *carex_15(), None),
        (
            "carex #16 (Laub 1979, Ex. 5, circulant, n = 64)",
            np.eye(64, k=-1) + np.eye(64) * -2.0 + np.rot90(sla.block_diag(1, np.zeros((62, 62)), 1)) + np.eye(64, k=1),
            np.eye(64),
            np.eye(64),
            np.eye(64),
            None,
        ),
        (
            "carex #17 (Laub 1979, Ex. 6, n = 21)",
            np.diag(np.ones(20), 1),
            np.flipud(np.eye(21, 1)),
            np.eye(21, 1) @ np.eye(21, 1).T,
            1.0,
            "Bad Residual Accuracy",
        ),
        ("carex #18 (Rosen/Wang 1992, heat flow, n = 100)", *carex_18(), None),
        ("carex #19 (Hench et al. 1995, springs and masses, l = 30)", *carex_19(), "Bad Residual Accuracy"),
        ("carex #20 (Lang/Penzl 1994, rotating axle, l = 211)", *carex_20(), "Bad Residual Accuracy"),
    ]
    return [(f"scipy-care-{k:02d}", *case) for k, case in enumerate(cases)]


def scipy_dare_cases():
    """SciPy's DARE cases: (name, origin, A, B, Q, R, known-failure reason)."""
    cases = [
        ("complex A; real B, Q, R", [[2, 1 - 2j], [0, -3j]], [[0], [1]], [[1, 0], [0, 2]], [[1]]),
        ("real A, Q, R; complex B", [[2, 1], [0, -1]], [[-2j], [1j]], [[1, 0], [0, 2]], [[1]]),
        ("real A, B; complex Q, R", [[3, 1], [0, -1]], [[1, 2], [1, 3]], [[1, 1 + 1j], [1 - 1j, 2]], [[2, -2j], [2j, 3]]),
        (
            "gh-2251 (Trac #1732)",
            [[0.63399379, 0.54906824, 0.76253406], [0.5404729, 0.53745766, 0.08731853], [0.27524045, 0.84922129, 0.4681622]],
            [[0.96861695], [0.05532739], [0.78934047]],
            np.eye(3),
            np.eye(1),
        ),
        ("darex #1", [[4, 3], [-4.5, -3.5]], [[1], [-1]], [[9, 6], [6, 4]], [[1]]),
        ("darex #2", [[0.9512, 0], [0, 0.9048]], [[4.877, 4.877], [-1.1895, 3.569]], [[0.005, 0], [0, 0.02]], [[1 / 3, 0], [0, 3]]),
        ("darex #3 (R = 0)", [[2, -1], [1, 0]], [[1], [0]], [[0, 0], [0, 1]], [[0]]),
        ("darex #4 (R singular, Q indefinite; S dropped as SciPy does)", [[0, 1], [0, -1]], [[1, 0], [2, 1]], np.array([[-4, -4], [-4, 7]]) * (1 / 11), [[9, 3], [3, 1]]),
        ("darex #5", [[0, 1], [0, 0]], [[0], [1]], [[1, 2], [2, 4]], [[1]]),
        (
            "darex #6",
            [[0.998, 0.067, 0, 0], [-0.067, 0.998, 0, 0], [0, 0, 0.998, 0.153], [0, 0, -0.153, 0.998]],
            [[0.0033, 0.0200], [0.1000, -0.0007], [0.0400, 0.0073], [-0.0028, 0.1000]],
            [[1.87, 0, 0, -0.244], [0, 0.744, 0.205, 0], [0, 0.205, 0.589, 0], [-0.244, 0, 0, 1.048]],
            np.eye(2),
        ),
        (
            "darex #7",
            [
                [0.984750, -0.079903, 0.0009054, -0.0010765],
                [0.041588, 0.998990, -0.0358550, 0.0126840],
                [-0.546620, 0.044916, -0.3299100, 0.1931800],
                [2.662400, -0.100450, -0.9245500, -0.2632500],
            ],
            [[0.0037112, 0.0007361], [-0.0870510, 9.3411e-6], [-1.198440, -4.1378e-4], [-3.192700, 9.2535e-4]],
            np.eye(4) * 1e-2,
            np.eye(2),
        ),
        (
            "darex #8",
            [
                [-0.6000000, -2.2000000, -3.6000000, -5.4000180],
                [1.0000000, 0.6000000, 0.8000000, 3.3999820],
                [0.0000000, 1.0000000, 1.8000000, 3.7999820],
                [0.0000000, 0.0000000, 0.0000000, -0.9999820],
            ],
            [[1.0, -1.0, -1.0, -1.0], [0.0, 1.0, -1.0, -1.0], [0.0, 0.0, 1.0, -1.0], [0.0, 0.0, 0.0, 1.0]],
            [[2, 1, 3, 6], [1, 2, 2, 5], [3, 2, 6, 11], [6, 5, 11, 22]],
            np.eye(4),
        ),
        (
            "darex #9",
            np.array(
                [
                    [95.4070, 1.9643, 0.3597, 0.0673, 0.0190],
                    [40.8490, 41.3170, 16.0840, 4.4679, 1.1971],
                    [12.2170, 26.3260, 36.1490, 15.9300, 12.3830],
                    [4.1118, 12.8580, 27.2090, 21.4420, 40.9760],
                    [0.1305, 0.5808, 1.8750, 3.6162, 94.2800],
                ]
            )
            * 0.01,
            np.array([[0.0434, -0.0122], [2.6606, -1.0453], [3.7530, -5.5100], [3.6076, -6.6000], [0.4617, -0.9148]]) * 0.01,
            np.eye(5),
            np.eye(2),
        ),
        (
            "darex #10",
            np.kron(np.eye(2), np.diag([1, 1], k=1)),
            np.kron(np.eye(2), np.array([[0], [0], [1]])),
            [[1, 1, 0, 0, 0, 0], [1, 1, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0], [0, 0, 0, 1, -1, 0], [0, 0, 0, -1, 1, 0], [0, 0, 0, 0, 0, 0]],
            [[3, 0], [0, 1]],
        ),
        (
            "darex #11",
            0.001
            * np.array(
                [
                    [870.1, 135.0, 11.59, 0.5014, -37.22, 0.3484, 0, 4.242, 7.249],
                    [76.55, 897.4, 12.72, 0.5504, -40.16, 0.3743, 0, 4.53, 7.499],
                    [-127.2, 357.5, 817, 1.455, -102.8, 0.987, 0, 11.85, 18.72],
                    [-363.5, 633.9, 74.91, 796.6, -273.5, 2.653, 0, 31.72, 48.82],
                    [-960, 1645.9, -128.9, -5.597, 71.42, 7.108, 0, 84.52, 125.9],
                    [-664.4, 112.96, -88.89, -3.854, 84.47, 13.6, 0, 144.3, 101.6],
                    [-410.2, 693, -54.71, -2.371, 66.49, 12.49, 0.1063, 99.97, 69.67],
                    [-179.9, 301.7, -23.93, -1.035, 60.59, 22.16, 0, 213.9, 35.54],
                    [-345.1, 580.4, -45.96, -1.989, 105.6, 19.86, 0, 219.1, 215.2],
                ]
            ),
            np.array(
                [
                    [4.7600, -0.5701, -83.6800],
                    [0.8790, -4.7730, -2.7300],
                    [1.4820, -13.1200, 8.8760],
                    [3.8920, -35.1300, 24.8000],
                    [10.3400, -92.7500, 66.8000],
                    [7.2030, -61.5900, 38.3400],
                    [4.4540, -36.8300, 20.2900],
                    [1.9710, -15.5400, 6.9370],
                    [3.7730, -30.2800, 14.6900],
                ]
            )
            * 0.001,
            np.diag([50.0, 0, 0, 0, 50, 0, 0, 0, 0]),
            np.eye(3),
        ),
        ("darex #12 (numerically least accurate)", [[0, 1e6], [0, 0]], [[0], [1]], np.eye(2), [[1]]),
        ("darex #13", np.array([[16, 10, -2], [10, 13, -8], [-2, -8, 7]]) * (1 / 9), np.eye(3), 1e6 * np.eye(3), 1e6 * np.eye(3)),
        (
            "darex #14 (a nearly uncontrollable mode at 1 - 1e-8)",
            [[1 - 1 / 1e8, 0, 0, 0], [1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]],
            [[1e-08], [0], [0], [0]],
            np.diag([0.0, 0, 0, 1]),
            [[0.25]],
        ),
        ("darex #15 (n = 100)", np.eye(100, k=1), np.flipud(np.eye(100, 1)), np.eye(100), [[1]]),
    ]
    return [(f"scipy-dare-{k:02d}", origin, a, b, q, r, None) for k, (origin, a, b, q, r) in enumerate(cases)]


# Generalized cases (test_solve_generalized_*_are) and gh-23336 (S without E).
G_A = [[2.769230e-01, 8.234578e-01, 9.502220e-01], [4.617139e-02, 6.948286e-01, 3.444608e-02], [9.713178e-02, 3.170995e-01, 4.387444e-01]]
G_B = [[3.815585e-01, 1.868726e-01], [7.655168e-01, 4.897644e-01], [7.951999e-01, 4.455862e-01]]
G_E = [[6.463130e-01, 2.760251e-01, 1.626117e-01], [7.093648e-01, 6.797027e-01, 1.189977e-01], [7.546867e-01, 6.550980e-01, 4.983641e-01]]
GH_A, GH_B, GH_R, GH_S = [[-0.9, 0.25], [0, -1.1]], [[0.23], [0.45]], [[0.45]], [[0.1], [0.2]]


def generalized_cases():
    """(name, origin, kind, A, B, Q, R, S, E)."""
    return [
        ("scipy-gcare-0", "generalized CARE, random, S = 0", "care", G_A, G_B, np.eye(3), np.eye(2), np.zeros((3, 2)), G_E),
        ("scipy-gcare-1", "generalized CARE, random, S = ones", "care", G_A, G_B, np.eye(3), np.eye(2), np.ones((3, 2)), G_E),
        ("scipy-gdare-0", "generalized DARE, random, S = 0", "dare", G_A, G_B, np.eye(3), np.eye(2), np.zeros((3, 2)), G_E),
        ("scipy-gdare-1", "generalized DARE, random, S = ones", "dare", G_A, G_B, np.eye(3), np.eye(2), np.ones((3, 2)), G_E),
        ("scipy-gh23336-care", "gh-23336: S without E", "care", GH_A, GH_B, np.eye(2), GH_R, GH_S, None),
        ("scipy-gh23336-dare", "gh-23336: S without E", "dare", GH_A, GH_B, np.eye(2), GH_R, GH_S, None),
        ("scipy-gh23336-care-e", "gh-23336: S with E = I", "care", GH_A, GH_B, np.eye(2), GH_R, GH_S, np.eye(2)),
    ]


# ------------------------------------------------------------ rispa's own --


def ring(spas, coupling=0.0):
    m, c, k, g = 0.02, 785.0, 785.0, 7.85e-5
    n = spas
    kk = k * np.eye(n)
    if coupling > 0 and n > 2:
        for i in range(n):
            j = (i + 1) % n
            kk[i, i] += coupling
            kk[j, j] += coupling
            kk[i, j] -= coupling
            kk[j, i] -= coupling
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-kk / m, -c / m * np.eye(n)]])
    b = np.vstack([np.zeros((n, n)), g / m * np.eye(n)])
    q = np.diag(np.r_[np.full(n, 1e6), np.full(n, 1.0)])
    r = np.eye(n) / 6.6e3**2
    return a, b, q, r


def own_cases():
    """(name, origin, A, B, Q, R) of rispa's own CARE problems."""
    rng = np.random.default_rng(2024)
    out = []
    for spas in (5, 20):
        out.append((f"ring-{spas}", f"the paper's ring of {spas} SPAs", *ring(spas)))
    out.append(("ring-coupled-8", "a ring of 8 coupled SPAs", *ring(8, 60.0)))
    for n, m in ((4, 1), (12, 3), (30, 5)):
        a = rng.standard_normal((n, n))
        b = rng.standard_normal((n, m))
        c = rng.standard_normal((n, n))
        out.append((f"random-{n}x{m}", "seeded random", a, b, c.T @ c, np.eye(m)))
    n, m = 6, 2
    a = rng.standard_normal((n, n))
    b = rng.standard_normal((n, m))
    c = rng.standard_normal((n, n))
    for sq, sr in ((1e6, 1e-6), (1e-6, 1e6), (1e8, 1.0), (1.0, 1e-8)):
        out.append((f"scaled-q{sq:g}-r{sr:g}", "badly scaled weights", a, b, sq * c.T @ c, sr * np.eye(m)))
    for damping in (1e-3, 1e-6):
        a = np.array([[-damping, 1, 0], [-1, -damping, 0], [0, 0, -1]])
        b = np.array([[0.0], [1.0], [1.0]])
        out.append((f"near-axis-{damping:g}", "a lightly damped mode Q barely sees", a, b, np.diag([1e-6, 0, 1]), [[1]]))
    # Indefinite Q with a stabilizing solution X = [[1, 1], [1, 1]] (worked by hand).
    out.append(("q-indefinite", "double integrator, Q = diag(1, -1)", [[0, 1], [0, 0]], [[0], [1]], np.diag([1.0, -1.0]), [[1]]))
    return out


def infeasible():
    """(name, A, B, Q, R, the rispa error variant) for problems without a stabilizing solution."""
    a = np.triu(np.ones((3, 3)))
    a[0, 1] = -1
    return [
        ("unstabilizable", [[1, 0], [0, -2]], [[0], [1]], np.eye(2), [[1]], "NotStabilizable"),
        ("undetectable-axis-mode", [[0, 1, 0], [-1, 0, 0], [0, 0, -1]], [[0], [1], [1]], np.diag([0, 0, 1.0]), [[1]], "NotDetectable"),
        ("r-singular", [[0, 1], [0, 0]], [[0, 1], [1, 0]], np.eye(2), [[1, 1], [1, 1]], "Singular"),
        # SciPy's test_infeasible (arXiv:1505.04861, with an indefinite R): the
        # Hamiltonian has eigenvalues on the imaginary axis.
        ("scipy-infeasible", a, np.array([[1, 1, 0], [0, 0, 1]]).T, np.full((3, 3), -2.0) + np.diag([8, -1, -1.9]), np.diag([-10, 0.1]), "EigenvaluesOnBoundary"),
    ]


# ------------------------------------------------------------------ output --


def encode(m):
    m = np.asarray(m)
    if np.iscomplexobj(m) and np.any(m.imag != 0):
        return {"re": m.real.tolist(), "im": m.imag.tolist()}
    m = m.real.astype(float)
    if m.size > 10000:
        i, j = np.nonzero(m)
        return {"shape": list(m.shape), "entries": [[int(a), int(b), float(m[a, b])] for a, b in zip(i, j)]}
    return m.tolist()


def entry(name, origin, kind, a, b, q, r, s=None, e=None, xfail=None):
    cplx = any(np.iscomplexobj(np.asarray(v)) for v in (a, b, q, r))
    dtype = complex if cplx else float
    a, b, q, r = (np.atleast_2d(np.asarray(v, dtype=dtype)) for v in (a, b, q, r))
    s = None if s is None else np.asarray(s, dtype=float)
    e = None if e is None else np.asarray(e, dtype=float)
    rec = {"name": name, "origin": origin, "a": encode(a), "b": encode(b), "q": encode(q), "r": encode(r)}
    if s is not None:
        rec["s"] = encode(s)
    if e is not None:
        rec["e"] = encode(e)
    rec["scipy_xfail"] = xfail
    solve = sla.solve_continuous_are if kind == "care" else sla.solve_discrete_are
    residual = care_residual if kind == "care" else dare_residual
    try:
        x = solve(a, b, q, r, e=e, s=s)
        res = residual(a, b, q, r, x, s, e)
        rec["scipy_residual"] = res if np.isfinite(res) else None
        if a.shape[0] <= STORE_X_UP_TO and np.all(np.isfinite(x)):
            rec["scipy_x"] = encode(x)
        rec["x_condition"] = condition(kind, a, b, q, r, x, s, e) if a.shape[0] <= STORE_X_UP_TO else None
    except (np.linalg.LinAlgError, ValueError) as exc:  # SciPy's failure is part of the reference
        rec["scipy_residual"] = None
        rec["scipy_error"] = f"{type(exc).__name__}: {exc}"
    return rec


def main():
    care, dare = [], []
    for name, origin, a, b, q, r, xfail in scipy_care_cases():
        care.append(entry(name, origin, "care", a, b, q, r, xfail=xfail))
    for name, origin, a, b, q, r, xfail in scipy_dare_cases():
        dare.append(entry(name, origin, "dare", a, b, q, r, xfail=xfail))
    for name, origin, kind, a, b, q, r, s, e in generalized_cases():
        (care if kind == "care" else dare).append(entry(name, origin, kind, a, b, q, r, s=s, e=e))
    exact = {
        "scipy-care-00": [[2, 1], [1, 2]],
        "scipy-care-01": ((1 + np.sqrt(2)) * np.array([[9, 6], [6, 4.0]])).tolist(),
        "scipy-care-10": [[2, 1], [1, 1]],
        "q-indefinite": [[1, 1], [1, 1]],
    }
    for name, origin, a, b, q, r in own_cases():
        care.append(entry(name, origin, "care", a, b, q, r))
    for rec in care:
        if rec["name"] in exact:
            rec["exact_x"] = exact[rec["name"]]
    for name, a, b, q, r, err in infeasible():
        rec = entry(name, "no stabilizing solution", "care", a, b, q, r)
        rec["expect_error"] = err
        care.append(rec)
    for name, origin, a, b, q, r in own_cases()[:-1]:
        # Exact zero-order hold at a step that keeps the discrete problem well scaled.
        a, b, q, r = (np.atleast_2d(np.asarray(v, dtype=float)) for v in (a, b, q, r))
        dt = 1e-3 if name.startswith("ring") else 0.1
        n, m = b.shape
        big = np.zeros((n + m, n + m))
        big[:n, :n], big[:n, n:] = a * dt, b * dt
        z = sla.expm(big)
        dare.append(entry(f"zoh-{name}", f"zero-order hold of {origin}", "dare", z[:n, :n], z[:n, n:], q * dt, r * dt))
    made = f"made by tests/data/riccati/make_reference.py with numpy {np.__version__}, scipy {scipy.__version__}"
    for fname, rows in (("care_reference.json", care), ("dare_reference.json", dare)):
        (HERE / fname).write_text(json.dumps({"made": made, "problems": rows}) + "\n")
        print(f"{fname}: {len(rows)} problems")
    return 0


if __name__ == "__main__":
    sys.exit(main())
