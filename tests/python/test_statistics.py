"""Every statistic rispa prints, recomputed with numpy from the raw recording.

The analysis table (final occlusion median and spread over repeats, settling
time, tracking bias, deviation and spread over repeats) is rebuilt here from
the recording's arrays, following the definitions in ``rispa analyze``'s
documentation, with no rispa code in the loop. The calibration's residuals
are recomputed from its own points, and its maps and sensor laws are checked
against the mock rig's ground truth (``/rispa/truth``), which rispa never
uses to fit.

The mock's seeds are drawn at random on every run (set ``RISPA_STATS_SEED``
to replay one); every failure message names the seed.
"""

from __future__ import annotations

import os
import random
from typing import Optional

import numpy as np
import pytest

import rispa

SEED = int(os.environ.get("RISPA_STATS_SEED") or random.SystemRandom().randrange(2**31))


@pytest.fixture(autouse=True)
def _name_the_seed() -> None:
    # Shown with a failing test's captured output.
    print(f"RISPA_STATS_SEED={SEED}")


def _trajectory_rows(topic: dict, repeat: int) -> np.ndarray:
    """Row mask of one repeat's trajectory phase (rest and settle left out)."""
    repeats = np.where(topic["repeat"] < 0, 0, topic["repeat"])
    phase = np.asarray(topic["phase"])
    return (repeats == repeat) & ((phase == "trajectory") | (phase == ""))


def _series(rec: rispa.Recording, repeat: int, spa: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(time since the repeat's first reference, reference in force, measurement) of one repeat."""
    ref, sens = rec.reference, rec.sensors
    r = _trajectory_rows(ref, repeat)
    ref_ns = ref["timestamp_ns"][r].astype(np.int64)
    ref_values = ref["occlusion"][r, spa]
    s = _trajectory_rows(sens, repeat) & sens["valid"][:, spa]
    sens_ns = sens["timestamp_ns"][s].astype(np.int64)
    measured = sens["occlusion"][s, spa]
    k = np.searchsorted(ref_ns, sens_ns, side="right")
    keep = k > 0
    times = (sens_ns[keep] - ref_ns[0]) / 1e9
    return times, ref_values[k[keep] - 1], measured[keep]


def _settling(times: np.ndarray, values: np.ndarray, target: float, step_secs: float, band: float) -> Optional[float]:
    after = times >= step_secs
    t, v = times[after], values[after]
    tolerance = band * abs(target - v[0])
    if tolerance == 0.0:
        return None
    outside = np.flatnonzero(np.abs(v - target) > tolerance)
    if outside.size == 0:
        return 0.0
    if outside[-1] + 1 >= v.size:
        return None
    return float(t[outside[-1] + 1] - t[0])


def _numpy_row(rec: rispa.Recording, spa: int, options) -> dict:
    finals, settling, errors = [], [], []
    by_ms: dict[int, list[float]] = {}
    moving = False
    for repeat in rec.repeats:
        times, reference, measured = _series(rec, repeat, spa)
        end = times[-1]
        finals.append(measured[times >= end - options.final_window_secs - 1e-9].mean())
        errors.append(measured - reference)
        for t, m in zip(np.round(times * 1e3).astype(int), measured):
            by_ms.setdefault(int(t), []).append(float(m))
        in_window = times >= end - options.final_window_secs
        moving |= bool(np.any(np.abs(reference[in_window] - reference[-1]) > 1e-9))
        changed = np.flatnonzero(np.abs(reference - reference[-1]) > 1e-12)
        step = 0 if changed.size == 0 else min(changed[-1] + 1, times.size - 1)
        settled = _settling(times, measured, finals[-1], times[step], options.settling_band)
        if settled is not None:
            settling.append(settled)
    e = np.concatenate(errors)
    spread = [np.var(v, ddof=1) for v in by_ms.values() if len(v) >= 2]
    return {
        "moving": moving,
        "final_median": float(np.median(finals)),
        "final_std": float(np.std(finals, ddof=1)),
        "settling_time_secs": float(np.median(settling)) if settling and not moving else None,
        "settled_repeats": len(settling),
        "tracking_bias": float(e.mean()),
        "tracking_error_std": float(np.std(e, ddof=1)),
        "tracking_error_rms": float(np.sqrt(np.mean(e**2))),
        "repeat_spread": float(np.sqrt(np.mean(spread))),
    }


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    d = tmp_path_factory.mktemp("statistics")
    out = {}
    for name, trajectory in {
        "step": rispa.generate_symmetric(0.6),
        "wave": rispa.generate_peristaltic(0.7, frequency_cpm=6.0, cycles=1.5),
    }.items():
        src, rec = str(d / f"{name}.mcap"), str(d / f"{name}.rec.mcap")
        trajectory.write(src)
        rispa.replay(src, rec, repeats=4, seed=SEED)
        out[name] = rec
    return out


@pytest.mark.parametrize("kind", ["step", "wave"])
def test_the_analysis_table_matches_numpy_on_the_raw_recording(recordings, kind):
    path = recordings[kind]
    rec = rispa.read(path)
    table = rispa.analyze(path)
    assert table.repeats == table.complete_repeats == len(rec.repeats) == 4
    close = dict(rel=1e-9, abs=1e-12)
    for row in table.rows:
        want = _numpy_row(rec, row.spa, table.options)
        m = row.measured
        assert row.moving is want["moving"], (SEED, row.spa)
        assert m.final_median == pytest.approx(want["final_median"], **close)
        assert m.final_std == pytest.approx(want["final_std"], **close)
        # Repeats on the mock differ (seeded noise and spread), so a spread
        # of zero would be a bug, not a coincidence.
        assert m.final_std > 0.0
        assert m.error == pytest.approx(want["final_median"] - row.target, **close)
        assert m.tracking_error_rms == pytest.approx(want["tracking_error_rms"], **close)
        if want["moving"]:
            assert m.settling_time_secs is None
            assert m.tracking_bias == pytest.approx(want["tracking_bias"], **close)
            assert m.tracking_error_std == pytest.approx(want["tracking_error_std"], **close)
            assert m.repeat_spread == pytest.approx(want["repeat_spread"], **close)
            assert m.repeat_spread > 0.0
        else:
            assert m.settled_repeats == want["settled_repeats"]
            assert m.settling_time_secs == pytest.approx(want["settling_time_secs"], **close)
            assert m.settling_time_secs > 0.0
    # The table's summary lines are the medians and maxima of its rows.
    errors = [abs(row.measured.error) for row in table.rows]
    assert table.median_abs_error == pytest.approx(float(np.median(errors)), **close)
    assert table.max_abs_error == pytest.approx(max(errors), **close)
    if kind == "wave":
        spreads = [row.measured.repeat_spread for row in table.rows]
        assert table.median_repeat_spread == pytest.approx(float(np.median(spreads)), **close)
        stds = [row.measured.tracking_error_std for row in table.rows]
        assert table.median_tracking_std == pytest.approx(float(np.median(stds)), **close)
    assert {row.moving for row in table.rows} == {kind == "wave"}


def _isotonic(values: np.ndarray) -> np.ndarray:
    """Least-squares non-decreasing fit (pool adjacent violators), for the check only."""
    blocks: list[list[float]] = []  # [mean, weight]
    for v in values:
        blocks.append([float(v), 1.0])
        while len(blocks) > 1 and blocks[-2][0] > blocks[-1][0]:
            (m1, w1), (m2, w2) = blocks[-2], blocks[-1]
            blocks[-2:] = [[(m1 * w1 + m2 * w2) / (w1 + w2), w1 + w2]]
    return np.concatenate([np.full(int(w), m) for m, w in blocks])


def _piecewise(x: np.ndarray, xs: list[float], ys: list[float]) -> np.ndarray:
    """The map between its points, extended along its end segments (as the rig applies it)."""
    xs_, ys_ = np.asarray(xs), np.asarray(ys)
    k = np.clip(np.searchsorted(xs_, x, side="right") - 1, 0, len(xs_) - 2)
    return ys_[k] + (x - xs_[k]) * (ys_[k + 1] - ys_[k]) / (xs_[k + 1] - xs_[k])


def _inverse_square(model: dict, counts: np.ndarray, lumen_radius_mm: float) -> np.ndarray:
    assert model["kind"] == "inverse_square", model
    law = model
    gap_mm = np.sqrt(law["gain_counts_mm2"] / (counts - law["offset_counts"])) - law["distance_mm"]
    return gap_mm / lumen_radius_mm


@pytest.fixture(scope="module")
def calibration(tmp_path_factory):
    d = tmp_path_factory.mktemp("calibration")
    return rispa.calibrate(str(d / "cal.json"), seed=SEED)


def test_the_calibration_residuals_match_numpy_on_its_points(calibration):
    pressures = np.array([p.pressure_kpa for p in calibration.points])
    reference = np.array([p.reference_occlusion for p in calibration.points])
    counts = np.array([[np.nan if c is None else c for c in p.counts] for p in calibration.points], dtype=float)
    close = dict(rel=1e-9, abs=1e-12)
    for i, spa in enumerate(calibration.spas):
        fitted = _piecewise(pressures, spa.pressure_kpa, spa.occlusion)
        residual = fitted - reference[:, i]
        assert spa.rms_residual == pytest.approx(float(np.sqrt(np.mean(residual**2))), **close)
        # Leave-one-out: each inner step predicted from its neighbours on the monotone fit.
        iso = _isotonic(reference[:, i])
        predicted = iso[:-2] + (pressures[1:-1] - pressures[:-2]) * (iso[2:] - iso[:-2]) / (pressures[2:] - pressures[:-2])
        loo = predicted - reference[1:-1, i]
        assert spa.interpolation_rms == pytest.approx(float(np.sqrt(np.mean(loo**2))), **close)
        assert spa.interpolation_rms > 0.0
        assert spa.occlusion_range == pytest.approx((fitted[0], fitted[-1]), **close)
    for i, sensor in enumerate(calibration.sensors):
        ok = np.isfinite(counts[:, i])
        assert sensor.points == int(ok.sum())
        residual = _inverse_square(sensor.model, counts[ok, i], calibration.lumen_radius_mm) - reference[ok, i]
        assert sensor.rms_residual == pytest.approx(float(np.sqrt(np.mean(residual**2))), **close)
        assert sensor.max_residual == pytest.approx(float(np.max(np.abs(residual))), **close)


# The mock's tracker and sensors carry noise: over 100 draws (20 seeds, 5
# SPAs) the RMS against the truth was 0.0015-0.0028 for both the sensor
# laws and the maps. Twice the largest: a law fitted to the wrong SPA's
# points, a map off by a step or an offset that is not subtracted lands far
# above it.
LAW_RMS = 0.006


def test_the_calibration_recovers_the_mock_rigs_truth(calibration):
    # The mock knows the true occlusion (/rispa/truth) that its sensors and
    # tracker only estimate with noise: the fitted maps must land on it.
    staircase = rispa.read(calibration.staircase_path)
    truth, sensors, command = staircase.truth, staircase.sensors, staircase.command
    assert len(truth["time_secs"]) > 0 and len(sensors["time_secs"]) > 0
    for i, sensor in enumerate(calibration.sensors):
        # The sensor law applied to every raw count the staircase recorded.
        valid = sensors["valid"][:, i]
        k = np.clip(np.searchsorted(truth["timestamp_ns"], sensors["timestamp_ns"][valid]), 0, len(truth["time_secs"]) - 1)
        estimate = _inverse_square(sensor.model, sensors["counts"][valid, i].astype(float), calibration.lumen_radius_mm)
        error = estimate - truth["occlusion"][k, i]
        assert np.sqrt(np.mean(error**2)) < LAW_RMS, (SEED, i, np.sqrt(np.mean(error**2)))
    # Each SPA's map against the true occlusion at the end of every step.
    step_ends = np.flatnonzero(np.diff(command["pressure_kpa"][:, 0]) != 0)
    for i, spa in enumerate(calibration.spas):
        t_ns = command["timestamp_ns"][step_ends]
        k = np.clip(np.searchsorted(truth["timestamp_ns"], t_ns) - 1, 0, len(truth["time_secs"]) - 1)
        held_kpa = command["pressure_kpa"][step_ends, i]
        mapped = _piecewise(held_kpa, spa.pressure_kpa, spa.occlusion)
        error = mapped - truth["occlusion"][k, i]
        assert np.sqrt(np.mean(error**2)) < LAW_RMS, (SEED, i, error)
