"""rispa.care / rispa.lqr against SciPy and python-control (slycot)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

import control
import rispa

#: Relative agreement required between rispa and the reference solvers.
RTOL = 1e-8


def random_stabilizable(rng: np.random.Generator, n: int, m: int):
    """A random CARE with a stabilizing solution: generic (A, B) is controllable,
    Q = CᵀC + εI is positive definite (so detectable), R symmetric positive definite.
    A is shifted so that a few of its modes are unstable."""
    a = rng.standard_normal((n, n)) - 0.5 * np.eye(n)
    b = rng.standard_normal((n, m))
    c = rng.standard_normal((max(1, n // 2), n))
    q = c.T @ c + 0.1 * np.eye(n)
    r_half = rng.standard_normal((m, m))
    r = r_half @ r_half.T + m * np.eye(m)
    return a, b, q, r


def relative(x: np.ndarray, reference: np.ndarray) -> float:
    return float(np.linalg.norm(x - reference) / np.linalg.norm(reference))


def care_residual(a, b, q, r, x, s=None) -> float:
    s = np.zeros_like(b) if s is None else s
    xb_s = x @ b + s
    res = a.T @ x + x @ a - xb_s @ np.linalg.solve(r, xb_s.T) + q
    scale = np.linalg.norm(q) + 2 * np.linalg.norm(a.T @ x) + np.linalg.norm(xb_s @ np.linalg.solve(r, xb_s.T))
    return float(np.linalg.norm(res) / scale)


def sorted_eigs(values: np.ndarray) -> np.ndarray:
    values = np.asarray(values, dtype=complex)
    return values[np.lexsort((values.imag, values.real))]


# Twenty seeded systems, 2 to 20 states, 1 to 4 inputs.
SYSTEMS = [(seed, n, 1 + seed % min(4, n)) for seed, n in enumerate(range(2, 21))] + [(99, 20, 5)]


@pytest.mark.parametrize(("seed", "n", "m"), SYSTEMS)
def test_care_matches_scipy_and_control(seed: int, n: int, m: int) -> None:
    rng = np.random.default_rng(seed)
    a, b, q, r = random_stabilizable(rng, n, m)
    x, l, g = rispa.care(a, b, q, r)

    assert x.shape == (n, n) and x.dtype == np.float64
    assert l.shape == (n,) and l.dtype == np.complex128
    assert g.shape == (m, n) and g.dtype == np.float64
    np.testing.assert_array_equal(x, x.T)

    x_scipy = scipy.linalg.solve_continuous_are(a, b, q, r)
    assert relative(x, x_scipy) <= RTOL

    x_ctrl, l_ctrl, g_ctrl = control.care(a, b, q, r)
    assert relative(x, x_ctrl) <= RTOL
    assert relative(g, g_ctrl) <= RTOL
    np.testing.assert_allclose(sorted_eigs(l), sorted_eigs(l_ctrl), rtol=1e-7, atol=1e-9)

    assert care_residual(a, b, q, r, x) <= 1e-10
    assert np.all(l.real < 0)
    np.testing.assert_allclose(g, np.linalg.solve(r, b.T @ x), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(sorted_eigs(l), sorted_eigs(np.linalg.eigvals(a - b @ g)), rtol=1e-7, atol=1e-9)


@pytest.mark.parametrize(("seed", "n", "m"), SYSTEMS[::4])
def test_lqr_matches_control_lqr(seed: int, n: int, m: int) -> None:
    rng = np.random.default_rng(1000 + seed)
    a, b, q, r = random_stabilizable(rng, n, m)
    k, s, e = rispa.lqr(a, b, q, r)
    k_ctrl, s_ctrl, e_ctrl = control.lqr(a, b, q, r)
    assert relative(k, k_ctrl) <= RTOL
    assert relative(s, s_ctrl) <= RTOL
    # Closed-loop eigenvalues of a non-normal A - BK are only defined to about
    # cond(V)·eps by any method, so the peers agree to 1e-6; rispa's own are
    # checked against numpy's eigvals of its A - BK to 1e-7 below.
    np.testing.assert_allclose(sorted_eigs(e), sorted_eigs(e_ctrl), rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(sorted_eigs(e), sorted_eigs(np.linalg.eigvals(a - b @ k)), rtol=1e-7, atol=1e-9)
    # The same solve as care, in python-control's other order.
    x, l, g = rispa.care(a, b, q, r)
    np.testing.assert_array_equal(k, g)
    np.testing.assert_array_equal(s, x)
    np.testing.assert_array_equal(e, l)


def test_cross_term_matches_scipy(rng: np.random.Generator) -> None:
    n, m = 6, 2
    a, b, q, r = random_stabilizable(rng, n, m)
    # A cross term small enough that [[Q, S], [Sᵀ, R]] stays positive definite.
    s = 0.05 * rng.standard_normal((n, m))
    x, _, g = rispa.care(a, b, q, r, S=s)
    x_scipy = scipy.linalg.solve_continuous_are(a, b, q, r, s=s)
    assert relative(x, x_scipy) <= RTOL
    np.testing.assert_allclose(g, np.linalg.solve(r, b.T @ x + s.T), rtol=1e-9, atol=1e-12)
    k, s_sol, _ = rispa.lqr(a, b, q, r, N=s)
    k_ctrl, s_ctrl, _ = control.lqr(a, b, q, r, s)
    assert relative(k, k_ctrl) <= RTOL
    assert relative(s_sol, s_ctrl) <= RTOL


def test_default_r_is_identity_and_array_likes_work() -> None:
    a = [[0.0, 1.0], [0.0, 0.0]]
    b = [0.0, 1.0]  # one input, as a 1-D column
    q = [[1.0, 0.0], [0.0, 1.0]]
    x, l, g = rispa.care(a, b, q)
    x2, _, _ = rispa.care(np.array(a), np.array([[0.0], [1.0]]), np.eye(2), np.eye(1))
    np.testing.assert_array_equal(x, x2)
    # The double integrator's LQR is known in closed form: K = [1, √3].
    np.testing.assert_allclose(g, [[1.0, np.sqrt(3.0)]], rtol=1e-12)
    assert np.all(l.real < 0)
    # A scalar R works for a single input.
    _, _, g_scalar = rispa.care(a, b, q, 4.0)
    _, _, g_matrix = rispa.care(a, b, q, [[4.0]])
    np.testing.assert_array_equal(g_scalar, g_matrix)


def exact_ring_care(ring: rispa.Ring, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The ring's CARE in closed form, for decoupled SPAs and diagonal weights.

    Each SPA is a 2-state system A_i = [[0, 1], [-a0, -a1]], B_i = [0, b] with
    weights diag(q1, q2) and r, whose stabilizing X_i = [[x1, x2], [x2, x3]] is
    x2 = q1 / (a0 + sqrt(a0² + g q1)), x3 = (2 x2 + q2) / (a1 + sqrt(a1² + g (2 x2 + q2))),
    x1 = a0 x3 + a1 x2 + g x2 x3 with g = b²/r, written without cancellation.
    """
    n = ring.n_spas
    a, b = ring.A, ring.B
    x = np.zeros((2 * n, 2 * n))
    for i in range(n):
        a0, a1, bi = -a[n + i, i], -a[n + i, n + i], b[n + i, i]
        q1, q2, ri = q[i, i], q[n + i, n + i], r[i, i]
        g = bi * bi / ri
        x2 = q1 / (a0 + np.sqrt(a0 * a0 + g * q1))
        x3 = (2 * x2 + q2) / (a1 + np.sqrt(a1 * a1 + g * (2 * x2 + q2)))
        x1 = a0 * x3 + a1 * x2 + g * x2 * x3
        x[i, i], x[i, n + i], x[n + i, i], x[n + i, n + i] = x1, x2, x2, x3
    return x


def test_ring_lqr_is_exact_and_at_least_as_accurate_as_the_references(ring: rispa.Ring) -> None:
    q, r = ring.weights()
    k, s, e = ring.lqr()
    assert k.shape == (ring.ninputs, ring.nstates)
    assert s.shape == (ring.nstates, ring.nstates)
    assert e.shape == (ring.nstates,)
    k2, s2, e2 = rispa.lqr(ring.A, ring.B, q, r)
    np.testing.assert_allclose(k, k2, rtol=1e-12)
    np.testing.assert_allclose(s, s2, rtol=1e-12)

    # The ring is badly scaled (poles near -1 and -3.5e4 1/s, Q ~ 1e6, R ~ 2e-8):
    # compare with the closed form, and with SciPy and slycot at their own accuracy.
    exact = exact_ring_care(ring, q, r)
    assert relative(s, exact) <= 1e-12
    np.testing.assert_allclose(k, np.linalg.solve(r, ring.B.T @ exact), rtol=1e-11, atol=1e-9)
    x_scipy = scipy.linalg.solve_continuous_are(ring.A, ring.B, q, r)
    _, s_ctrl, e_ctrl = control.lqr(ring.A, ring.B, q, r)
    for reference in (x_scipy, s_ctrl):
        assert relative(s, exact) <= max(1e-12, relative(reference, exact))
        assert relative(s, reference) <= max(RTOL, 2 * relative(reference, exact))
    assert care_residual(ring.A, ring.B, q, r, s) <= care_residual(ring.A, ring.B, q, r, x_scipy) + 1e-14
    assert care_residual(ring.A, ring.B, q, r, s) <= 1e-10
    # The poles against the closed form: SPA 0's 2×2 block of A − B R⁻¹Bᵀ X_exact
    # (the SPAs are identical and decoupled, so every pole is one of its two).
    n = ring.n_spas
    closed = ring.A - ring.B @ np.linalg.solve(r, ring.B.T @ exact)
    exact_poles = np.linalg.eigvals(closed[np.ix_([0, n], [0, n])])
    for pole in e:
        assert min(abs(pole - p) / abs(p) for p in exact_poles) <= 1e-9, pole
    # python-control's copies of each five-fold pole scatter (the eigenvalues of
    # a multiple pole are ill-conditioned: 1.1e-5 relative seen with one LAPACK),
    # so it is held to its own accuracy.
    np.testing.assert_allclose(sorted_eigs(e), sorted_eigs(e_ctrl), rtol=1e-4)
    # Identical SPAs: every closed-loop pole appears n times.
    slowest = sorted_eigs(e)[-ring.n_spas :]
    np.testing.assert_allclose(slowest, slowest[0], rtol=1e-8)


def test_ring_with_spread_and_coupling_is_as_accurate_as_scipy() -> None:
    ring = rispa.Ring(
        spas=6, params={"fabrication_spread": 0.04, "ring": {"coupling_stiffness_n_per_m": 50.0}}, seed=3
    )
    q, r = ring.weights()
    k, s, _ = ring.lqr()
    x_scipy = scipy.linalg.solve_continuous_are(ring.A, ring.B, q, r)
    own, peer = care_residual(ring.A, ring.B, q, r, s), care_residual(ring.A, ring.B, q, r, x_scipy)
    assert own <= max(1e-12, peer)
    assert relative(s, x_scipy) <= 1e-6
    assert np.all(np.linalg.eigvals(ring.A - ring.B @ k).real < 0)


def test_not_stabilizable_raises_solver_error() -> None:
    a = np.diag([1.0, -1.0])
    b = np.array([[0.0], [1.0]])  # the unstable mode at +1 is not reached
    with pytest.raises(rispa.SolverError) as info:
        rispa.care(a, b, np.eye(2), np.eye(1))
    assert isinstance(info.value, np.linalg.LinAlgError)
    assert isinstance(info.value, rispa.RispaError)
    assert "stabilizable" in str(info.value)
    with pytest.raises(rispa.SolverError):
        rispa.lqr(a, b, np.eye(2), np.eye(1))


def test_undetectable_axis_mode_raises_solver_error() -> None:
    # A mode on the imaginary axis that Q does not see: no stabilizing solution.
    a = np.array([[0.0, 1.0], [-1.0, 0.0]])
    b = np.zeros((2, 1))
    with pytest.raises(rispa.SolverError):
        rispa.care(a, b, np.zeros((2, 2)), np.eye(1))


@pytest.mark.parametrize(("seed", "n", "m"), SYSTEMS[::3])
def test_dare_and_dlqr_match_scipy_and_control(seed: int, n: int, m: int) -> None:
    rng = np.random.default_rng(2000 + seed)
    a, b, q, r = random_stabilizable(rng, n, m)
    a = a / np.max(np.abs(np.linalg.eigvals(a))) * 1.1  # a few modes just outside the unit circle
    x, l, g = rispa.dare(a, b, q, r)
    x_scipy = scipy.linalg.solve_discrete_are(a, b, q, r)
    assert relative(x, x_scipy) <= RTOL
    np.testing.assert_allclose(g, np.linalg.solve(r + b.T @ x @ b, b.T @ x @ a), rtol=1e-8, atol=1e-12)
    assert np.all(np.abs(l) < 1)
    k, s, e = rispa.dlqr(a, b, q, r)
    k_ctrl, s_ctrl, e_ctrl = control.dlqr(a, b, q, r)
    assert relative(k, k_ctrl) <= RTOL
    assert relative(s, s_ctrl) <= RTOL
    np.testing.assert_allclose(sorted_eigs(e), sorted_eigs(e_ctrl), rtol=1e-7, atol=1e-9)


def test_lyap_and_dlyap_match_scipy(rng: np.random.Generator) -> None:
    n = 7
    a = rng.standard_normal((n, n)) - 4 * np.eye(n)
    q_half = rng.standard_normal((n, n))
    q = q_half @ q_half.T
    x = rispa.lyap(a, q)
    np.testing.assert_allclose(x, scipy.linalg.solve_continuous_lyapunov(a, -q), rtol=1e-9)
    np.testing.assert_allclose(x, control.lyap(a, q), rtol=1e-9)
    a_d = a / (2 * np.max(np.abs(np.linalg.eigvals(a))))
    x_d = rispa.dlyap(a_d, q)
    np.testing.assert_allclose(x_d, scipy.linalg.solve_discrete_lyapunov(a_d, q), rtol=1e-9)
    # Sylvester forms: A X + X Q + C = 0 and A X Qᵀ - X + C = 0.
    b = rng.standard_normal((3, 3)) - 4 * np.eye(3)
    c = rng.standard_normal((n, 3))
    x_s = rispa.lyap(a, b, c)
    np.testing.assert_allclose(a @ x_s + x_s @ b + c, 0, atol=1e-10)
    b_d = b / (2 * np.max(np.abs(np.linalg.eigvals(b))))
    x_ds = rispa.dlyap(a_d, b_d, c)
    np.testing.assert_allclose(a_d @ x_ds @ b_d.T - x_ds + c, 0, atol=1e-10)


def test_system_objects_stand_for_a_and_b(ring: rispa.Ring) -> None:
    """lqr/care/dlqr/dare(sys, Q, R) as python-control takes them: a Ring, a StateSpace."""
    q, r = ring.weights()
    by_matrices = rispa.lqr(ring.A, ring.B, q, r)
    for got, want in zip(rispa.lqr(ring, q, r), by_matrices):
        np.testing.assert_array_equal(got, want)
    x, _, g = rispa.care(ring, q, R=r)
    np.testing.assert_array_equal(x, by_matrices[1])

    rng = np.random.default_rng(5)
    a, b, q, r = random_stabilizable(rng, 4, 2)
    sys = control.ss(a, b, np.eye(4), np.zeros((4, 2)))
    k, s, e = rispa.lqr(sys, q, r)
    k_ctrl, s_ctrl, _ = control.lqr(sys, q, r)
    assert relative(k, k_ctrl) <= RTOL and relative(s, s_ctrl) <= RTOL

    # A discrete-time system: lqr hands it to dlqr, as python-control does.
    ad = a / (1.1 * np.max(np.abs(np.linalg.eigvals(a))))
    sysd = control.ss(ad, b, np.eye(4), np.zeros((4, 2)), dt=0.1)
    k_d, s_d, _ = rispa.dlqr(sysd, q, r)
    np.testing.assert_array_equal(rispa.lqr(sysd, q, r)[0], k_d)
    k_ctrl, s_ctrl, _ = control.dlqr(sysd, q, r)
    assert relative(k_d, k_ctrl) <= RTOL and relative(s_d, s_ctrl) <= RTOL
    x_d, _, _ = rispa.dare(sysd, q, r)
    np.testing.assert_array_equal(x_d, s_d)


def test_system_object_misuse_is_refused() -> None:
    sys = control.ss(-np.eye(2), np.ones((2, 1)), np.eye(2), np.zeros((2, 1)))
    with pytest.raises(rispa.InvalidInputError, match="discrete-time"):
        rispa.dlqr(sys, np.eye(2), np.eye(1))
    with pytest.raises(TypeError, match="multiple values for argument 'B'"):
        rispa.lqr(sys, np.eye(2), B=np.ones((2, 1)))
    with pytest.raises(TypeError, match="unexpected keyword argument 'Z'"):
        rispa.care(-np.eye(2), np.ones((2, 1)), np.eye(2), Z=1)
    with pytest.raises(TypeError, match="missing required argument 'Q'"):
        rispa.lqr(sys)
    with pytest.raises(TypeError, match="at most 5 positional"):
        rispa.lqr(-np.eye(2), np.ones((2, 1)), np.eye(2), np.eye(1), np.zeros((2, 1)), np.eye(2))


# --- Riccati generality: the cases SciPy solves, SciPy's and python-control's signatures ---


def assert_same_spectrum(got, want, rtol: float) -> None:
    """Each eigenvalue of `got` is within rtol·max|λ| of a distinct one of `want`."""
    want = list(np.asarray(want, dtype=complex))
    scale = max(abs(w) for w in want)
    for g in np.asarray(got, dtype=complex):
        k = int(np.argmin([abs(g - w) for w in want]))
        assert abs(g - want[k]) <= rtol * scale, (g, want[k])
        want.pop(k)


def residual_generalized(kind: str, a, b, q, r, x, s=None, e=None) -> float:
    """rispa's relative residual of the generalized (complex) CARE or DARE."""
    n, m = b.shape
    s = np.zeros((n, m)) if s is None else s
    e = np.eye(n) if e is None else e
    h = lambda v: v.conj().T  # noqa: E731
    if kind == "care":
        axe = h(a) @ x @ e
        f = h(e) @ x @ b + s
        quad = f @ np.linalg.solve(r, h(f))
        res = axe + h(axe) - quad + q
        return float(np.linalg.norm(res) / (np.linalg.norm(q) + 2 * np.linalg.norm(axe) + np.linalg.norm(quad)))
    axa, exe = h(a) @ x @ a, h(e) @ x @ e
    f = h(a) @ x @ b + s
    quad = f @ np.linalg.solve(r + h(b) @ x @ b, h(f))
    res = axa - exe - quad + q
    denom = np.linalg.norm(q) + np.linalg.norm(axa) + np.linalg.norm(exe) + np.linalg.norm(quad)
    return float(np.linalg.norm(res) / denom)


CAREX_INDEFINITE_Q = {
    # CAREX #3, #4, #11 (SciPy's test cases 2, 3, 10): smallest eigenvalue of Q −5e-4, −0.14, −13.
    "carex-3": (
        np.array([[0, 1, 0, 0], [0, -1.89, 0.39, -5.53], [0, -0.034, -2.98, 2.43], [0.034, -0.0011, -0.99, -0.21]]),
        np.array([[0, 0], [0.36, -1.6], [-0.95, -0.032], [0.03, 0]]),
        np.array(
            [
                [2.313, 2.727, 0.688, 0.023],
                [2.727, 4.271, 1.148, 0.323],
                [0.688, 1.148, 0.313, 0.102],
                [0.023, 0.323, 0.102, 0.083],
            ]
        ),
        np.eye(2),
    ),
    "carex-11": (np.array([[3, 1.0], [4, 2]]), np.array([[1.0], [1]]), np.array([[-11, -5], [-5, -2.0]]), np.eye(1)),
}


@pytest.mark.parametrize("name", sorted(CAREX_INDEFINITE_Q))
def test_indefinite_q_is_solved_as_scipy_does(name: str) -> None:
    a, b, q, r = CAREX_INDEFINITE_Q[name]
    assert np.linalg.eigvalsh(q).min() < 0
    x, l, g = rispa.care(a, b, q, r)
    x_scipy = scipy.linalg.solve_continuous_are(a, b, q, r)
    assert care_residual(a, b, q, r, x) <= max(care_residual(a, b, q, r, x_scipy), 1e-15)
    assert relative(x, x_scipy) <= 1e-7
    assert np.all(np.linalg.eigvals(a - b @ g).real < 0)
    # lqr solves it too, but says that the cost is not convex.
    with pytest.warns(UserWarning, match="not positive semidefinite"):
        k, s, _ = rispa.lqr(a, b, q, r)
    np.testing.assert_array_equal(s, x)


def test_generalized_care_and_dare_match_scipy_and_slycot(rng: np.random.Generator) -> None:
    n, m = 5, 2
    a, b, q, r = random_stabilizable(rng, n, m)
    e = np.eye(n) + 0.3 * rng.standard_normal((n, n))
    s = 0.05 * rng.standard_normal((n, m))
    x, l, g = rispa.care(a, b, q, r, s, e)
    x_scipy = scipy.linalg.solve_continuous_are(a, b, q, r, e=e, s=s)
    assert relative(x, x_scipy) <= RTOL
    assert residual_generalized("care", a, b, q, r, x, s, e) <= max(residual_generalized("care", a, b, q, r, x_scipy, s, e), 1e-15)
    np.testing.assert_allclose(g, np.linalg.solve(r, b.T @ x @ e + s.T), rtol=1e-9, atol=1e-12)
    x_ctrl, l_ctrl, g_ctrl = control.care(a, b, q, r, s, e)
    assert relative(x, x_ctrl) <= RTOL and relative(g, g_ctrl) <= RTOL
    assert_same_spectrum(l, l_ctrl, rtol=1e-7)
    assert_same_spectrum(l, scipy.linalg.eigvals(a - b @ g, e), rtol=1e-7)

    ad = a / (1.2 * np.max(np.abs(np.linalg.eigvals(np.linalg.solve(e, a)))))
    x, l, g = rispa.dare(ad, b, q, r, s, e)
    x_scipy = scipy.linalg.solve_discrete_are(ad, b, q, r, e=e, s=s)
    assert relative(x, x_scipy) <= RTOL
    assert residual_generalized("dare", ad, b, q, r, x, s, e) <= max(residual_generalized("dare", ad, b, q, r, x_scipy, s, e), 1e-15)
    x_ctrl, l_ctrl, g_ctrl = control.dare(ad, b, q, r, s, e)
    assert relative(x, x_ctrl) <= RTOL and relative(g, g_ctrl) <= RTOL
    assert np.all(np.abs(l) < 1)


SCIPY_COMPLEX_DARE = [
    # SciPy's DARE test cases 0-2.
    (np.array([[2, 1 - 2j], [0, -3j]]), np.array([[0], [1]]), np.array([[1, 0], [0, 2]]), np.array([[1]])),
    (np.array([[2, 1], [0, -1]]), np.array([[-2j], [1j]]), np.array([[1, 0], [0, 2]]), np.array([[1]])),
    (np.array([[3, 1], [0, -1]]), np.array([[1, 2], [1, 3]]), np.array([[1, 1 + 1j], [1 - 1j, 2]]), np.array([[2, -2j], [2j, 3]])),
]


@pytest.mark.parametrize("case", range(len(SCIPY_COMPLEX_DARE)))
def test_complex_data_is_solved_as_scipy_does(case: int) -> None:
    a, b, q, r = (np.asarray(v, dtype=complex) for v in SCIPY_COMPLEX_DARE[case])
    x, l, g = rispa.dare(a, b, q, r)
    assert x.dtype == np.complex128 and g.dtype == np.complex128
    np.testing.assert_allclose(x, x.conj().T, atol=1e-15 * np.linalg.norm(x))
    x_scipy = scipy.linalg.solve_discrete_are(a, b, q, r)
    assert relative(x, x_scipy) <= RTOL
    assert residual_generalized("dare", a, b, q, r, x) <= max(residual_generalized("dare", a, b, q, r, x_scipy), 1e-15)
    assert np.all(np.abs(np.linalg.eigvals(a - b @ g)) < 1)
    # The continuous-time equation of the same (shifted to a stabilizable) data.
    x, _, g = rispa.care(a - 4 * np.eye(2), b, q, r)
    x_scipy = scipy.linalg.solve_continuous_are(a - 4 * np.eye(2), b, q, r)
    assert relative(x, x_scipy) <= RTOL
    assert np.all(np.linalg.eigvals(a - 4 * np.eye(2) - b @ g).real < 0)


@pytest.mark.parametrize(
    ("name", "a", "b", "q", "r"),
    [
        # DAREX #3: R = 0; #4: R singular and Q indefinite; #14: the mode at
        # 1 − 1e-8 is inside the unit circle (stabilizable), B = 1e-8 barely moves it.
        ("darex-3", [[2, -1], [1, 0]], [[1], [0]], [[0, 0], [0, 1]], [[0]]),
        ("darex-4", [[0, 1], [0, -1]], [[1, 0], [2, 1]], np.array([[-4, -4], [-4, 7]]) / 11, [[9, 3], [3, 1]]),
        (
            "darex-14",
            [[1 - 1e-8, 0, 0, 0], [1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]],
            [[1e-8], [0], [0], [0]],
            np.diag([0.0, 0, 0, 1]),
            [[0.25]],
        ),
    ],
)
def test_singular_r_and_near_boundary_modes_are_solved_as_scipy_does(name, a, b, q, r) -> None:
    a, b, q, r = (np.asarray(v, dtype=float) for v in (a, b, q, r))
    x, l, g = rispa.dare(a, b, q, r)
    x_scipy = scipy.linalg.solve_discrete_are(a, b, q, r)
    assert residual_generalized("dare", a, b, q, r, x) <= max(residual_generalized("dare", a, b, q, r, x_scipy), 1e-15)
    assert np.all(np.abs(np.linalg.eigvals(a - b @ g)) < 1)
    if name != "darex-14":  # X is determined only to ~1e-8 there (κ ≈ 2e8)
        assert relative(x, x_scipy) <= RTOL


def test_anti_stabilizing_solutions_match_slycot(rng: np.random.Generator) -> None:
    a, b, q, r = random_stabilizable(rng, 4, 2)
    x, l, g = rispa.care(a, b, q, r, stabilizing=False)
    x_ctrl, l_ctrl, _ = control.care(a, b, q, r, stabilizing=False)
    assert relative(x, x_ctrl) <= RTOL
    assert np.all(np.linalg.eigvals(a - b @ g).real > 0)
    assert care_residual(a, b, q, r, x) <= 1e-12
    ad = a / (1.2 * np.max(np.abs(np.linalg.eigvals(a))))
    x, l, g = rispa.dare(ad, b, q, r, stabilizing=False)
    x_ctrl, _, _ = control.dare(ad, b, q, r, stabilizing=False)
    assert relative(x, x_ctrl) <= 1e-6
    assert np.all(np.abs(np.linalg.eigvals(ad - b @ g)) > 1)


def test_integral_action_matches_python_control(rng: np.random.Generator) -> None:
    a, b, _, r = random_stabilizable(rng, 4, 2)
    c = rng.standard_normal((2, 4))
    q = np.eye(6)
    sys = control.ss(a, b, np.eye(4), np.zeros((4, 2)))
    k, s, e = rispa.lqr(sys, q, r, integral_action=c)
    k_ctrl, s_ctrl, _ = control.lqr(sys, q, r, integral_action=c)
    assert k.shape == (2, 6)
    assert relative(k, k_ctrl) <= RTOL and relative(s, s_ctrl) <= RTOL
    ad = a / (1.2 * np.max(np.abs(np.linalg.eigvals(a))))
    sysd = control.ss(ad, b, np.eye(4), np.zeros((4, 2)), dt=0.1)
    k, s, _ = rispa.dlqr(sysd, q, r, integral_action=c)
    k_ctrl, s_ctrl, _ = control.dlqr(sysd, q, r, integral_action=c)
    assert relative(k, k_ctrl) <= RTOL and relative(s, s_ctrl) <= RTOL
    with pytest.raises(rispa.InvalidInputError, match="integral_action"):
        rispa.lqr(sys, q, r, integral_action=np.ones((2, 3)))
    with pytest.raises(rispa.InvalidInputError, match=r"Q: expected shape \(6, 6\)"):
        rispa.lqr(sys, np.eye(4), r, integral_action=c)


def test_generalized_lyapunov_equations_match_slycot(rng: np.random.Generator) -> None:
    n = 5
    a = rng.standard_normal((n, n)) - 3 * np.eye(n)
    e = np.eye(n) + 0.2 * rng.standard_normal((n, n))
    q_half = rng.standard_normal((n, n))
    q = q_half @ q_half.T
    x = rispa.lyap(a, q, E=e)
    np.testing.assert_allclose(x, control.lyap(a, q, E=e), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(a @ x @ e.T + e @ x @ a.T + q, 0, atol=1e-12 * np.linalg.norm(q))
    ad = a / (2 * np.max(np.abs(scipy.linalg.eigvals(a, e))))
    x = rispa.dlyap(ad, q, E=e)
    np.testing.assert_allclose(x, control.dlyap(ad, q, E=e), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(ad @ x @ ad.T - e @ x @ e.T + q, 0, atol=1e-12 * np.linalg.norm(q))
    # method is taken for python-control's signature.
    np.testing.assert_array_equal(rispa.lyap(a, q, method="slycot"), rispa.lyap(a, q))


def test_new_options_refuse_bad_values_in_one_line() -> None:
    a, b, q = -np.eye(2), np.ones((2, 1)), np.eye(2)
    cases = [
        (lambda: rispa.care(a, b, q, E=np.zeros((2, 2))), "E must be nonsingular"),
        (lambda: rispa.dare(a / 2, b, q, E=[[1, 2], [2, 4]]), "E must be nonsingular"),
        (lambda: rispa.care(a, b, q, E=np.eye(3)), r"E: expected shape \(2, 2\)"),
        (lambda: rispa.care(a, b, q, method="qz"), "method: expected one of auto, schur, sign, slycot, scipy"),
        (lambda: rispa.care(a, b, q, stabilizing="no"), "stabilizing: expected True or False"),
        (lambda: rispa.care(a, b, q, R=[[0.0]]), "R must be nonsingular"),
        (lambda: rispa.lyap(a, q, C=np.ones((2, 1)), E=np.eye(2)), "not both"),
        (lambda: rispa.lyap(a, q, E=np.zeros((2, 2))), "E must be nonsingular"),
        (lambda: rispa.dlyap(a / 2, q, method="bilinear"), "method: expected one of"),
        (lambda: rispa.lqr(a * 1j, b, q), "A: complex values are not allowed in lqr"),
    ]
    for call, message in cases:
        with pytest.raises(rispa.InvalidInputError, match=message) as info:
            call()
        assert "\n" not in str(info.value)


def test_methods_by_name_agree(rng: np.random.Generator) -> None:
    a, b, q, r = random_stabilizable(rng, 6, 2)
    x, _, _ = rispa.care(a, b, q, r)
    for method in ("auto", "schur", "sign", "slycot", "scipy"):
        x_m, _, _ = rispa.care(a, b, q, r, method=method)
        assert relative(x_m, x) <= 1e-10, method
