"""The controllers from Python: finite-horizon LQR, the SDRE on a calibration, their errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

import rispa


@pytest.fixture(scope="module")
def calibration_path(tmp_path_factory) -> str:
    d = tmp_path_factory.mktemp("controllers")
    return rispa.calibrate(str(d / "cal.json"), seed=7).path


def _error_at(run, target: float, time_secs: float) -> float:
    k = int(np.argmin(np.abs(run.time_secs - time_secs)))
    assert run.time_secs[k] == pytest.approx(time_secs)
    return float(np.max(np.abs(run.occlusion[k] - target)))


@pytest.mark.parametrize("target", [0.4, 0.6, 0.8])
def test_finite_horizon_reaches_the_target_at_the_horizon(target: float) -> None:
    run = rispa.generate_symmetric(target, controller="finite-horizon", horizon_secs=2.0)
    lqr = rispa.generate_symmetric(target)
    assert _error_at(run, target, 2.0) <= 0.01
    assert _error_at(lqr, target, 2.0) > _error_at(run, target, 2.0)
    record = json.loads(run.metadata["controller"])
    assert record["kind"] == "finite-horizon"
    assert record["spec"] == {
        "kind": "finite_horizon",
        "horizon_secs": 2.0,
        "terminal_weight": rispa.DEFAULTS["generate.terminal_weight"],
    }


def test_the_sdre_runs_on_a_calibration_and_records_it(calibration_path: str) -> None:
    run = rispa.generate_symmetric(0.4, controller="sdre", calibration=calibration_path)
    np.testing.assert_allclose(run.occlusion[-1], 0.4, atol=0.005)
    assert json.loads(run.metadata["controller"])["kind"] == "sdre"
    assert "calibrated" in run.metadata["static_map"]


def test_closed_loop_replay_with_each_controller(tmp_path, calibration_path: str) -> None:
    trajectory = str(tmp_path / "t.mcap")
    rispa.generate_symmetric(0.6, rate_hz=50.0).write(trajectory)
    for controller in ("lqr", "finite-horizon", "sdre"):
        out = str(tmp_path / f"{controller}.mcap")
        report = rispa.replay(
            trajectory,
            out,
            closed_loop=True,
            calibration=calibration_path,
            controller=controller,
            seed=7,
        )
        assert report.status == "completed", controller
        # The vent after the run was checked: every channel came down.
        assert isinstance(report.vent, rispa.VentCheck)
        assert report.vent.vented and report.vent.not_vented == (), controller
        assert report.vent.check_secs > 0 and len(report.vent.last_pressure_pa) == 5
        assert all(abs(p) <= 3e3 for p in report.vent.last_pressure_pa)
        phases = set(rispa.read(out).sensors["phase"])
        assert "release" in phases and "trajectory" in phases
        assert rispa.analyze(out).median_abs_error <= 0.01, controller
        control = json.loads(rispa.read(out).metadata["rispa"]["control"])
        assert control["controller"]["kind"] == controller.replace("-", "_")


@pytest.mark.parametrize(
    ("kwargs", "expect"),
    [
        ({"controller": "pid"}, "lqr, finite-horizon, sdre"),
        ({"controller": "finite-horizon", "horizon_secs": -1.0}, "horizon_secs = -1"),
        ({"controller": "finite-horizon", "terminal_weight": -3.0}, "terminal_weight = -3"),
        ({"controller": "lqr", "horizon_secs": 2.0}, "finite-horizon controller only"),
        ({"horizon_secs": 2.0}, "finite-horizon controller only"),
        ({"controller": "sdre"}, "needs a nonlinear map"),
        ({"controller": 3}, "controller: expected one of"),
    ],
)
def test_bad_controller_options_are_one_line(kwargs, expect: str) -> None:
    with pytest.raises(rispa.InvalidInputError) as info:
        rispa.generate_symmetric(0.6, **kwargs)
    message = str(info.value)
    assert expect in message and "\n" not in message


def test_a_controller_without_the_closed_loop_is_refused(tmp_path) -> None:
    trajectory = str(tmp_path / "t.mcap")
    rispa.generate_symmetric(0.6, duration_secs=1.0).write(trajectory)
    out = tmp_path / "o.mcap"
    with pytest.raises(rispa.InvalidInputError, match="closed loop only"):
        rispa.replay(trajectory, str(out), controller="sdre")
    assert not out.exists()
