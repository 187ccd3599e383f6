#!/usr/bin/env python3
"""Writes the CARE/DARE reference problems of rispa's tests (care_reference.json,
dare_reference.json) with SciPy's solutions and residuals.

Problems: examples of the CAREX collection (Abels & Benner, "CAREX - a
collection of benchmark examples for continuous-time algebraic Riccati
equations", version 2.0, SLICOT Working Note 1999-14), built here from their
published definitions with the collection's default parameters (and, where
the collection gives one, its exact solution); the paper's ring of identical
SPAs (n-fold repeated eigenvalues); badly scaled Q and R; lightly damped
modes near the imaginary axis; seeded random systems; and the DARE
counterparts by exact zero-order hold. Infeasible problems are listed with
the error rispa must raise.

    python3 tests/data/riccati/make_reference.py   # needs numpy and scipy

The residual is the one on rispa's CareSolution/DareSolution::relative_residual.
"""

import json
import sys
from pathlib import Path

import numpy as np
import scipy
import scipy.linalg as sla


def care_residual(a, b, q, r, x):
    f = b.T @ x
    quad = f.T @ np.linalg.solve(r, f)
    ax = a.T @ x
    res = ax + ax.T - quad + q
    return float(np.linalg.norm(res) / (np.linalg.norm(q) + 2 * np.linalg.norm(ax) + np.linalg.norm(quad)))


def dare_residual(a, b, q, r, x):
    f = b.T @ x @ a
    quad = f.T @ np.linalg.solve(r + b.T @ x @ b, f)
    axa = a.T @ x @ a
    res = axa - x - quad + q
    return float(np.linalg.norm(res) / (np.linalg.norm(q) + np.linalg.norm(axa) + np.linalg.norm(x) + np.linalg.norm(quad)))


def carex():
    """(name, A, B, Q, R, exact X or None)."""
    out = []
    # 1.1 Laub 1979, Ex. 1.
    out.append(("carex-1.1", [[0, 1], [0, 0]], [[0], [1]], np.diag([1.0, 2.0]), [[1]], [[2, 1], [1, 2]]))
    # 1.2 Laub 1979, Ex. 2.
    t = 1 + np.sqrt(2)
    out.append(("carex-1.2", [[4, 3], [-4.5, -3.5]], [[1], [-1]], [[9, 6], [6, 4]], [[1]], (t * np.array([[9, 6], [6, 4]])).tolist()))
    # 2.1 Arnold/Laub 1984, Ex. 1: (A, B) unstabilizable as ε → 0 (ε = 1e-6).
    e = 1e-6
    c = np.array([[1.0, 1.0]])
    x12 = 1 / (2 + np.hypot(1, e))
    x = [[(1 + np.hypot(1, e)) / e / e, x12], [x12, (1 - e * x12) * (1 + e * x12) / 4]]
    out.append(("carex-2.1", np.diag([1.0, -2.0]), [[e], [0]], c.T @ c, [[1]], x))
    # 2.3 Kenney/Laub/Wette 1989, Ex. 2: ill conditioned as ε → ∞ (ε = 1e7).
    e = 1e7
    s = np.sqrt(1 + 2 * e)
    out.append(("carex-2.3", [[0, e], [0, 0]], [[0], [1]], np.eye(2), [[1]], [[s / e, 1], [1, s]]))
    # 2.4 Bai/Qian 1994: ill-conditioned Hamiltonian as ε → 0 (ε = 1e-6).
    e = 1e-6
    t = e + 1
    x11 = (2 * t + np.sqrt(2) * (np.sqrt(t * t + 1) + e)) / 2
    x21 = x11 / (x11 - t)
    out.append(("carex-2.4", [[t, 1], [1, t]], np.eye(2), e * e * np.eye(2), np.eye(2), [[x11, x21], [x21, x11]]))
    # 2.6 Petkov et al. 1987: increasingly badly scaled Hamiltonian (ε = 1e7).
    e = 1e7
    v = np.eye(3) - 2 / 3 * np.ones((3, 3))
    a = v @ np.diag([e, 2 * e, 3 * e]) @ v
    q = v @ np.diag([1 / e, 1, e]) @ v
    t = e * e
    d = [t + np.sqrt(t * t + 1), 2 * t + np.sqrt(4 * t * t + e), 3 * t + e * np.sqrt(9 * t + 1)]
    out.append(("carex-2.6", a, np.eye(3), q, e * np.eye(3), v @ np.diag(d) @ v))
    # 2.7 Chow/Kokotovic 1976: magnetic tape (ε = 1e-6).
    e = 1e-6
    a = np.zeros((4, 4))
    a[0, 1], a[1, 2] = 0.4, 0.345
    a[2, 1], a[2, 2], a[2, 3], a[3, 3] = -0.524 / e, -0.465 / e, 0.262 / e, -1 / e
    b = np.zeros((4, 1))
    b[3, 0] = 1 / e
    c = np.zeros((2, 4))
    c[0, 0] = c[1, 2] = 1
    out.append(("carex-2.7", a, b, c.T @ c, [[1]], None))
    # 2.8 Arnold/Laub 1984, Ex. 2: poor separation of the closed-loop spectrum (ε = 1e-6).
    e = 1e-6
    a = np.array([[-e, 1, 0, 0], [-1, -e, 0, 0], [0, 0, e, 1], [0, 0, -1, e]])
    b = np.ones((4, 1))
    c = np.ones((1, 4))
    out.append(("carex-2.8", a, b, c.T @ c, [[1]], None))
    # 3.1 Laub 1979, Ex. 4: string of high-speed vehicles (l = 20, n = 39).
    l = 20
    n = 2 * l - 1
    a = np.zeros((n, n))
    b = np.zeros((n, l))
    c = np.zeros((l - 1, n))
    for i in range(1, n + 1):
        if i % 2 == 1:
            a[i - 1, i - 1] = -1
            b[i - 1, (i + 1) // 2 - 1] = 1
        else:
            a[i - 1, i - 2] = 1
            a[i - 1, i] = -1
            c[i // 2 - 1, i - 1] = 1
    out.append(("carex-3.1", a, b, 10 * c.T @ c, np.eye(l), None))
    # 3.2 Laub 1979, Ex. 5: circulant matrices (n = 64), exact solution.
    n = 64
    a = -2 * np.eye(n) + np.eye(n, k=1) + np.eye(n, k=-1)
    a[0, n - 1] = a[n - 1, 0] = 1
    th = 2 * np.pi / n
    cs = np.cos(th * np.arange(n))
    lam = -2 + 2 * cs + np.sqrt(5 + 4 * cs * (cs - 2))
    col = np.array([np.dot(lam, np.cos(th * np.arange(n) * j)) / n for j in range(n)])
    x = np.array([[col[(i - j) % n] for j in range(n)] for i in range(n)])
    out.append(("carex-3.2", a, np.eye(n), np.eye(n), np.eye(n), x))
    # 4.1 Laub 1979, Ex. 6: ill-conditioned Riccati equation (n = 21, q = r = 1).
    n = 21
    a = np.eye(n, k=1)
    b = np.zeros((n, 1))
    b[n - 1, 0] = 1
    q = np.zeros((n, n))
    q[0, 0] = 1
    out.append(("carex-4.1", a, b, q, [[1]], None))
    # 4.3 Hench et al. 1995: coupled springs, dashpots and masses (l = 30, μ = δ = 4, κ = 1).
    l, mu, delta, kappa = 30, 4.0, 4.0, 1.0
    n = 2 * l
    a = np.zeros((n, n))
    a[:l, l:] = np.eye(l)
    t = kappa / mu
    a[l, 0], a[l, 1] = -t, t
    a[n - 1, l - 2], a[n - 1, l - 1] = t, -t
    for i in range(2, l):
        a[l + i - 1, i - 1] = -2 * t
        a[l + i - 1, i] = t
        a[l + i - 1, i - 2] = t
    a[l:, l:] += -delta / mu * np.eye(l)
    b = np.zeros((n, 2))
    b[l, 0] = 1 / mu
    b[n - 1, 1] = -1 / mu
    out.append(("carex-4.3", a, b, np.eye(n), np.eye(2), None))
    return out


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


def others():
    rng = np.random.default_rng(2024)
    out = []
    for spas in (5, 20):
        out.append((f"ring-{spas}", *ring(spas), None))
    out.append(("ring-coupled-8", *ring(8, 60.0), None))
    for n, m in ((4, 1), (12, 3), (30, 5)):
        a = rng.standard_normal((n, n))
        b = rng.standard_normal((n, m))
        c = rng.standard_normal((n, n))
        out.append((f"random-{n}x{m}", a, b, c.T @ c, np.eye(m), None))
    n, m = 6, 2
    a = rng.standard_normal((n, n))
    b = rng.standard_normal((n, m))
    c = rng.standard_normal((n, n))
    for sq, sr in ((1e6, 1e-6), (1e-6, 1e6), (1e8, 1.0), (1.0, 1e-8)):
        out.append((f"scaled-q{sq:g}-r{sr:g}", a, b, sq * c.T @ c, sr * np.eye(m), None))
    for damping in (1e-3, 1e-6):
        a = np.array([[-damping, 1, 0], [-1, -damping, 0], [0, 0, -1]])
        b = np.array([[0.0], [1.0], [1.0]])
        out.append((f"near-axis-{damping:g}", a, b, np.diag([1e-6, 0, 1]), [[1]], None))
    return out


def infeasible():
    """(name, A, B, Q, R, the rispa error variant)."""
    return [
        ("unstabilizable", [[1, 0], [0, -2]], [[0], [1]], np.eye(2), [[1]], "NotStabilizable"),
        ("undetectable-axis-mode", [[0, 1, 0], [-1, 0, 0], [0, 0, -1]], [[0], [1], [1]], np.diag([0, 0, 1.0]), [[1]], "NotDetectable"),
        ("r-singular", [[0, 1], [0, 0]], [[0, 1], [1, 0]], np.eye(2), [[1, 1], [1, 1]], "NotPositiveDefinite"),
        ("q-indefinite", [[0, 1], [0, 0]], [[0], [1]], np.diag([1.0, -1.0]), [[1]], "NotPositiveSemidefinite"),
    ]


def entry(name, a, b, q, r, kind):
    a, b, q, r = (np.asarray(v, dtype=float) for v in (a, b, q, r))
    rec = {"name": name, "a": a.tolist(), "b": b.tolist(), "q": q.tolist(), "r": r.tolist()}
    try:
        x = sla.solve_continuous_are(a, b, q, r) if kind == "care" else sla.solve_discrete_are(a, b, q, r)
        res = care_residual(a, b, q, r, x) if kind == "care" else dare_residual(a, b, q, r, x)
        rec["scipy_x"] = x.tolist() if np.all(np.isfinite(x)) else None
        rec["scipy_residual"] = res if np.isfinite(res) else None
    except Exception as exc:  # SciPy's failure is part of the reference
        rec["scipy_x"] = None
        rec["scipy_residual"] = None
        rec["scipy_error"] = f"{type(exc).__name__}: {exc}"
    return rec


def main():
    here = Path(__file__).resolve().parent
    care = []
    for name, a, b, q, r, x in carex() + others():
        rec = entry(name, a, b, q, r, "care")
        rec["exact_x"] = None if x is None else np.asarray(x, dtype=float).tolist()
        care.append(rec)
    for name, a, b, q, r, err in infeasible():
        rec = entry(name, a, b, q, r, "care")
        rec["expect_error"] = err
        care.append(rec)
    dare = []
    for name, a, b, q, r, _ in carex()[:2] + others():
        # Exact zero-order hold at a step that keeps the discrete problem well scaled.
        a, b, q, r = (np.asarray(v, dtype=float) for v in (a, b, q, r))
        dt = 1e-3 if name.startswith("ring") else 0.1
        n, m = b.shape
        big = np.zeros((n + m, n + m))
        big[:n, :n], big[:n, n:] = a * dt, b * dt
        e = sla.expm(big)
        dare.append(entry(f"zoh-{name}", e[:n, :n], e[:n, n:], q * dt, r * dt, "dare"))
    made = f"made by tests/data/riccati/make_reference.py with numpy {np.__version__}, scipy {scipy.__version__}"
    for fname, rows in (("care_reference.json", care), ("dare_reference.json", dare)):
        (here / fname).write_text(json.dumps({"made": made, "problems": rows}, indent=None) + "\n")
        print(f"{fname}: {len(rows)} problems")
    return 0


if __name__ == "__main__":
    sys.exit(main())
