"""rispa.Ring: the state-space model, its static map and parameters."""

from __future__ import annotations

import numpy as np
import pytest

import rispa


def test_matrices_have_the_documented_shapes(ring: rispa.Ring) -> None:
    n = 5
    assert (ring.n_spas, ring.nstates, ring.ninputs, ring.noutputs) == (n, 2 * n, n, n)
    for name, shape in {"A": (2 * n, 2 * n), "B": (2 * n, n), "C": (n, 2 * n), "D": (n, n)}.items():
        matrix = getattr(ring, name)
        assert isinstance(matrix, np.ndarray)
        assert matrix.dtype == np.float64
        assert matrix.shape == shape, name
    # x = [q, q̇]: the upper blocks are [0, I], B acts on accelerations only, y = q.
    np.testing.assert_array_equal(ring.A[:n, :n], 0)
    np.testing.assert_array_equal(ring.A[:n, n:], np.eye(n))
    np.testing.assert_array_equal(ring.B[:n], 0)
    assert np.all(np.diag(ring.B[n:]) > 0)
    np.testing.assert_array_equal(ring.C, np.hstack([np.eye(n), np.zeros((n, n))]))
    np.testing.assert_array_equal(ring.D, 0)
    # Decoupled SPAs: stiffness and damping blocks are diagonal.
    for block in (ring.A[n:, :n], ring.A[n:, n:]):
        np.testing.assert_array_equal(block, np.diag(np.diag(block)))
        assert np.all(np.diag(block) < 0)


@pytest.mark.parametrize("spas", [1, 2, 3, 8])
def test_any_spa_count(spas: int) -> None:
    ring = rispa.Ring(spas=spas)
    assert ring.A.shape == (2 * spas, 2 * spas)
    assert ring.B.shape == (2 * spas, spas)
    assert ring.spa_angles_rad.shape == (spas,)
    np.testing.assert_allclose(np.diff(ring.spa_angles_rad), 2 * np.pi / spas)


@pytest.mark.parametrize(("pressure_kpa", "occlusion"), [(-80, 0.12), (80, 0.80), (140, 1.00)])
def test_static_map_reproduces_the_paper(ring: rispa.Ring, pressure_kpa: float, occlusion: float) -> None:
    static = ring.static_occlusion(pressure_kpa)
    assert static.shape == (5,)
    np.testing.assert_allclose(static, occlusion, atol=0.03)


def test_static_map_agrees_with_the_matrices(ring: rispa.Ring) -> None:
    # At rest: 0 = A x + B u + w, so x = -A⁻¹ (B u + w) and q = C x.
    pressure_kpa = np.array([-60.0, -10.0, 0.0, 50.0, 120.0])
    x = -np.linalg.solve(ring.A, ring.B @ (pressure_kpa * 1e3) + ring.drift)
    q_mm = ring.C @ x * 1e3
    np.testing.assert_allclose(q_mm / ring.lumen_radius_mm, ring.static_occlusion(pressure_kpa), rtol=1e-12)


def test_hold_pressure_inverts_the_static_map(ring: rispa.Ring) -> None:
    occlusion = np.array([[0.2, 0.4, 0.6, 0.8, 1.0], [0.5] * 5])
    pressure = ring.hold_pressure_kpa(occlusion)
    assert pressure.shape == (2, 5)
    np.testing.assert_allclose(ring.static_occlusion(pressure), occlusion, rtol=1e-12)
    np.testing.assert_allclose(ring.hold_pressure_kpa("80%"), ring.hold_pressure_kpa(0.8))
    low, high = ring.pressure_range_kpa
    assert (low, high) == (-80.0, 140.0)
    limits = ring.holdable_occlusion_range()
    assert limits.shape == (5, 2)
    np.testing.assert_allclose(limits[:, 0], ring.static_occlusion(low))
    np.testing.assert_allclose(limits[:, 1], ring.static_occlusion(high))


def test_closed_loop_is_stable_with_a_dominant_time_constant_near_the_papers(ring: rispa.Ring) -> None:
    k, _, e = ring.lqr()
    assert np.all(e.real < 0)
    assert np.all(np.linalg.eigvals(ring.A - ring.B @ k).real < 0)
    time_constant_secs = -1.0 / e.real.max()
    assert 0.5 <= time_constant_secs <= 1.0


def test_how_many_fit() -> None:
    # The paper: five SPAs fit at 80 % with a 5.8 mm tip.
    assert rispa.max_spas_that_fit(0.8, tip_width_mm=5.8) == 5
    assert rispa.max_spas_that_fit(0.8) == 5
    assert rispa.max_spas_that_fit("80%") == 5
    assert rispa.max_spas_that_fit(0.9, tip_width_mm=5.8) < 5
    assert rispa.max_spas_that_fit(0.4, tip_width_mm=5.8) > 5
    assert rispa.max_spas_that_fit(1.0) == 1
    assert rispa.Ring().max_spas_that_fit(0.8) == 5
    # Twice the lumen, twice the circumference: about twice as many.
    assert rispa.max_spas_that_fit(0.8, tip_width_mm=5.8, lumen_radius_mm=50) in (10, 11)


def test_area_occlusion(ring: rispa.Ring) -> None:
    assert ring.area_occlusion(0.0) == pytest.approx(0.0)
    assert ring.area_occlusion(1.0) == pytest.approx(1.0)
    # Equal tips: the polygon scales with (1 - ε), its area with (1 - ε)².
    assert ring.area_occlusion(0.8) == pytest.approx(1 - 0.2**2)
    values = ring.area_occlusion(np.array([[0.0] * 5, [0.5] * 5]))
    np.testing.assert_allclose(values, [0.0, 0.75])
    assert np.isnan(rispa.Ring(spas=2).area_occlusion(0.5))


def test_params_round_trip_and_overrides(tmp_path) -> None:
    default = rispa.Ring()
    params = default.params
    assert params["geometry"]["n_spas"] == 5
    assert len(params["spas"]) == 5
    again = rispa.Ring(params=params)
    np.testing.assert_array_equal(again.A, default.A)
    np.testing.assert_array_equal(again.B, default.B)
    assert rispa.Ring(params=default).params == params

    heavier = rispa.Ring(params={"spa": {"mass_kg": 0.04}})
    np.testing.assert_allclose(heavier.B[5:], default.B[5:] / 2)
    assert heavier.params["spas"][0]["mass_kg"] == 0.04

    one = rispa.Ring(params={"spa_override": [{"index": 2, "stiffness_n_per_m": 700}]})
    stiffness = -np.diag(one.A[5:, :5]) * np.array([s["mass_kg"] for s in one.params["spas"]])
    np.testing.assert_allclose(stiffness[2], 700)
    assert stiffness[0] != pytest.approx(700)

    toml_file = tmp_path / "params.toml"
    toml_file.write_text("[spa]\nmass_kg = 0.04\n\n[valve]\npressure_max_pa = 150000.0\n")
    from_file = rispa.Ring(params=toml_file)
    np.testing.assert_array_equal(from_file.B, heavier.B)
    assert from_file.pressure_range_kpa == (-80.0, 150.0)
    assert rispa.Ring(params=str(toml_file)).pressure_range_kpa == (-80.0, 150.0)


def test_fabrication_spread_is_seeded() -> None:
    params = {"fabrication_spread": 0.04}
    a = rispa.Ring(params=params, seed=7)
    b = rispa.Ring(params=params, seed=7)
    c = rispa.Ring(params=params, seed=8)
    np.testing.assert_array_equal(a.A, b.A)
    assert not np.array_equal(a.A, c.A)
    stiffness = -np.diag(a.A[5:, :5])
    assert np.ptp(stiffness) > 0
    nominal = -rispa.Ring().A[5, 0]
    assert np.all(np.abs(stiffness / nominal - 1) <= 0.04 + 1e-12)


def test_spa_count_follows_full_params() -> None:
    three = rispa.Ring(spas=3)
    assert rispa.Ring(params=three.params).n_spas == 3
    with pytest.raises(rispa.InvalidInputError, match="spas"):
        rispa.Ring(spas=5, params=three.params)
