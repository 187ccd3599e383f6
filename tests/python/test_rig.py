"""The mock rig from Python: calibrate, replay (open and closed loop), read, analyze."""

import os

import numpy as np
import pytest

import rispa


@pytest.fixture(scope="module")
def rig_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("rig")
    trajectory = str(d / "sym60.mcap")
    rispa.generate_symmetric(0.6).write(trajectory)
    calibration = rispa.calibrate(str(d / "cal.json"), seed=0)
    return d, trajectory, calibration


def test_mock_rig_construction():
    rig = rispa.MockRig(spas=4, seed=3, faults=["sensor-dropout:1@2.0"])
    assert rig.spas == 4 and rig.seed == 3
    assert len(rig.faults) == 1
    assert rispa.MockRig().spas == 5


@pytest.mark.parametrize(
    "kwargs",
    [{"spas": 0}, {"spas": -2}, {"seed": -1}, {"faults": ["nonsense"]}, {"faults": ["leak:9@1"]}],
)
def test_mock_rig_bad_args(kwargs):
    with pytest.raises(ValueError):
        rispa.MockRig(**kwargs)


def test_calibrate_fits_each_spa(rig_files):
    d, _, calibration = rig_files
    assert len(calibration.spas) == 5
    assert len(calibration.sensors) == 5
    for spa in calibration.spas:
        assert len(spa.pressure_kpa) == len(spa.occlusion) >= 2
        assert np.isfinite(spa.rms_residual)
    assert os.path.exists(calibration.path)
    assert os.path.exists(calibration.staircase_path)


def test_replay_open_loop(rig_files):
    d, trajectory, _ = rig_files
    out = str(d / "open.mcap")
    report = rispa.replay(trajectory, out, repeats=3, seed=0)
    assert report.status == "completed"
    assert report.repeats_completed == 3
    assert report.path == out
    assert set(report.jitter.to_dict()) >= {"ticks", "mean_secs", "p99_secs", "max_secs"}
    sensors = rispa.read(out).sensors
    assert sorted(set(sensors["repeat"].tolist())) == [0, 1, 2]
    assert "repeat" in rispa.read(out).truth
    table = rispa.analyze(out)
    assert table.repeats == 3 and len(table.rows) == 5
    errors = [abs(row.measured.error) for row in table.rows]
    assert np.median(errors) <= 0.02
    assert table.median_abs_error <= 0.02


def test_replay_closed_loop(rig_files):
    d, trajectory, calibration = rig_files
    out = str(d / "closed.mcap")
    report = rispa.replay(
        trajectory, out, repeats=3, closed_loop=True, calibration=calibration.path
    )
    assert report.status == "completed"
    table = rispa.analyze(out)
    assert table.median_abs_error <= 0.01


def test_replay_wrong_spa_count_writes_nothing(rig_files):
    d, trajectory, _ = rig_files
    out = d / "wrong.mcap"
    with pytest.raises(ValueError):
        rispa.replay(trajectory, str(out), rig=rispa.MockRig(spas=4))
    assert not out.exists()


def test_real_time_refused(rig_files):
    d, trajectory, _ = rig_files
    with pytest.raises(ValueError):
        rispa.replay(trajectory, str(d / "rt.mcap"), speed=1)
    assert not (d / "rt.mcap").exists()


def test_closed_loop_needs_calibration(rig_files):
    d, trajectory, _ = rig_files
    with pytest.raises(ValueError):
        rispa.replay(trajectory, str(d / "nocal.mcap"), closed_loop=True)


def test_missing_files_raise(tmp_path):
    with pytest.raises(FileNotFoundError):
        rispa.replay(str(tmp_path / "none.mcap"), str(tmp_path / "out.mcap"))
    with pytest.raises(FileNotFoundError):
        rispa.analyze(str(tmp_path / "none.mcap"))
    assert not (tmp_path / "out.mcap").exists()
