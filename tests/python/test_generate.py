"""Scenario generation: the paper's steps, full closure and the stomach wave."""

from __future__ import annotations

import numpy as np
import pytest

import rispa
from support import FULL_CLOSURE, PAPER_STEPS, settling_time_secs

PRESSURE_MIN_KPA, PRESSURE_MAX_KPA = -80.0, 140.0


def test_arrays_have_one_row_per_sample(steps) -> None:
    run = steps[0.8]
    n_samples = 10 * 20 + 1
    assert len(run) == n_samples
    assert run.n_spas == 5 and run.rate_hz == 20.0 and run.duration_secs == pytest.approx(10.0)
    np.testing.assert_allclose(run.time_secs, np.arange(n_samples) / 20.0, atol=1e-12)
    for name in (
        "reference_occlusion",
        "reference_displacement_mm",
        "pressure_kpa",
        "displacement_mm",
        "velocity_mm_s",
        "occlusion",
    ):
        array = getattr(run, name)
        assert array.shape == (n_samples, 5), name
        assert array.dtype == np.float64, name
        assert np.all(np.isfinite(array)), name
    assert run.clamped.shape == (n_samples, 5) and run.clamped.dtype == np.bool_
    assert run.area_occlusion.shape == (n_samples,)
    # Units: occlusion is q / R0, displacements in mm, velocity its derivative in mm/s.
    np.testing.assert_allclose(run.displacement_mm, run.occlusion * run.lumen_radius_mm, rtol=1e-12)
    np.testing.assert_allclose(run.reference_displacement_mm, run.reference_occlusion * 25.0, rtol=1e-12)
    numeric = np.gradient(run.displacement_mm[:, 0], run.time_secs)
    assert np.max(np.abs(numeric[40:] - run.velocity_mm_s[40:, 0])) < 0.05 * np.max(np.abs(run.velocity_mm_s[:, 0]))
    np.testing.assert_array_equal(run.reference_occlusion, 0.8)


@pytest.mark.parametrize("target", PAPER_STEPS)
def test_symmetric_steps_meet_the_paper(steps, target: float) -> None:
    run = steps[target]
    occlusion = run.occlusion
    # Each SPA ends within 0.5 % of its target ...
    np.testing.assert_allclose(occlusion[-1], target, atol=0.005)
    # ... settles (2 % band of the step) in 2.5 to 3.5 s ...
    for spa in range(run.n_spas):
        settle = settling_time_secs(run.time_secs, occlusion[:, spa], target)
        assert 2.5 <= settle <= 3.5, (spa, settle)
    # ... and every pressure stays inside the valve range.
    assert run.pressure_kpa.min() >= PRESSURE_MIN_KPA
    assert run.pressure_kpa.max() <= PRESSURE_MAX_KPA
    # rispa's own summary agrees with the independent measure.
    for row in run.summary():
        assert row["settling_time_secs"] == pytest.approx(
            settling_time_secs(run.time_secs, occlusion[:, row["spa"]], target)
        )
        assert row["final_occlusion"] == pytest.approx(occlusion[-1, row["spa"]])


def test_steps_start_retracted_and_log_start_and_stop(steps) -> None:
    run = steps[0.4]
    # Fully retracted: at rest under the lowest valve pressure (about 12 %).
    np.testing.assert_allclose(run.occlusion[0], rispa.Ring().static_occlusion(-80.0), rtol=1e-12)
    kinds = [event["kind"] for event in run.events]
    assert kinds[0] == "start" and kinds[-1] == "stop"
    assert all(set(event) == {"time_secs", "kind", "spa", "message"} for event in run.events)


def test_full_closure(full_closure) -> None:
    final = full_closure.occlusion[-1]
    assert final[0] >= 0.99
    np.testing.assert_allclose(final[1:], 0.8, atol=0.005)
    assert full_closure.pressure_kpa.min() >= PRESSURE_MIN_KPA
    assert full_closure.pressure_kpa.max() <= PRESSURE_MAX_KPA
    np.testing.assert_allclose(full_closure.reference_occlusion[-1], FULL_CLOSURE)
    # The same scenario given as text, as on the command line.
    again = rispa.generate_asymmetric("1.0,0.8,80%,0.8,0.8", duration_secs=1)
    np.testing.assert_array_equal(again.occlusion, full_closure.occlusion[:21])


def test_wave_has_the_commanded_period_and_amplitude(wave) -> None:
    times = wave.time_secs
    occlusion = wave.occlusion[:, 0]
    assert wave.duration_secs == pytest.approx(60.0)
    # Period from the spectrum: the strongest non-DC bin of 60 s of signal.
    spectrum = np.abs(np.fft.rfft(occlusion[:-1] - occlusion[:-1].mean()))
    frequencies_hz = np.fft.rfftfreq(len(occlusion) - 1, d=1.0 / wave.rate_hz)
    assert 1.0 / frequencies_hz[np.argmax(spectrum)] == pytest.approx(20.0, rel=0.02)
    # Period from peak spacing: one peak per 20 s cycle.
    peaks = [k for k in range(1, len(occlusion) - 1) if occlusion[k] >= occlusion[k - 1] and occlusion[k] > occlusion[k + 1]]
    peaks = [k for k in peaks if occlusion[k] > 0.5]
    assert len(peaks) == 3
    np.testing.assert_allclose(np.diff(times[peaks]), 20.0, atol=0.2)
    # The peaks reach the commanded amplitude (and the troughs the baseline).
    np.testing.assert_allclose(occlusion[peaks], 0.6, atol=0.02)
    assert occlusion[len(occlusion) // 3 : 2 * len(occlusion) // 3].min() == pytest.approx(0.2, abs=0.02)
    # It follows the commanded raised cosine.
    reference = 0.2 + 0.4 * (1 - np.cos(2 * np.pi * times / 20.0)) / 2
    np.testing.assert_allclose(wave.reference_occlusion[:, 0], reference, atol=1e-9)
    assert np.max(np.abs(occlusion - reference)) < 0.05
    assert wave.pressure_kpa.min() >= PRESSURE_MIN_KPA and wave.pressure_kpa.max() <= PRESSURE_MAX_KPA


def test_custom_targets(tmp_path) -> None:
    times = [0.0, 4.0, 8.0]
    rows = [[0.3] * 5, [0.7, 0.6, 0.5, 0.4, 0.3], [0.5] * 5]
    run = rispa.generate_custom(times, rows, duration_secs=14)
    assert run.n_spas == 5
    np.testing.assert_allclose(run.reference_occlusion[80], rows[1])  # t = 4 s
    np.testing.assert_allclose(run.reference_occlusion[40], np.mean([rows[0], rows[1]], axis=0))
    np.testing.assert_allclose(run.occlusion[-1], 0.5, atol=0.005)
    csv = tmp_path / "targets.csv"
    csv.write_text("time_secs,a,b,c,d,e\n0,0.3,0.3,0.3,0.3,0.3\n4,70%,0.6,0.5,0.4,0.3\n8,0.5,0.5,0.5,0.5,0.5\n")
    t, o = rispa.read_targets(csv)
    np.testing.assert_allclose(t, times)
    np.testing.assert_allclose(o, rows)
    from_csv = rispa.generate_custom(t, o, duration_secs=14)
    # "70%" is 0.7 up to rounding.
    np.testing.assert_allclose(from_csv.occlusion, run.occlusion, rtol=1e-12)


def test_options_and_determinism() -> None:
    a = rispa.generate_symmetric(0.6, spas=3, duration_secs=2, rate_hz=50)
    assert a.occlusion.shape == (101, 3)
    b = rispa.generate_symmetric("60%", spas=3, duration_secs=2, rate_hz=50)
    np.testing.assert_array_equal(a.occlusion, b.occlusion)
    np.testing.assert_array_equal(a.pressure_kpa, b.pressure_kpa)
    started = rispa.generate_symmetric(0.6, duration_secs=1, initial_occlusion=0.6)
    np.testing.assert_allclose(started.occlusion, 0.6, atol=1e-6)
    by_name = rispa.generate("symmetric", 0.6, spas=3, duration_secs=2, rate_hz=50)
    np.testing.assert_array_equal(by_name.occlusion, a.occlusion)
    heavier = rispa.generate_symmetric(0.6, duration_secs=2, params={"spa": {"mass_kg": 0.04}})
    assert not np.array_equal(heavier.occlusion, rispa.generate_symmetric(0.6, duration_secs=2).occlusion)


def test_clamps_are_reported() -> None:
    # Valves too weak for a fast response: the controller saturates and says so.
    run = rispa.generate_symmetric(0.8, duration_secs=3, params={"controller": {"pressure_scale_pa": 60000.0}})
    assert run.clamped.any()
    np.testing.assert_array_less(run.pressure_kpa, PRESSURE_MAX_KPA + 1e-9)
    clamped_pressures = run.pressure_kpa[run.clamped]
    assert np.all(np.isclose(clamped_pressures, PRESSURE_MIN_KPA) | np.isclose(clamped_pressures, PRESSURE_MAX_KPA))
    assert any(event["kind"] == "clamp" for event in run.events)
