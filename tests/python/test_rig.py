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


def test_mock_rig_takes_a_twin_as_dict_or_file(tmp_path):
    rig = rispa.MockRig(config={"plant": {"stiffness_scale": 1.3}})
    assert rig.config["plant"]["stiffness_scale"] == 1.3
    assert "twin" in repr(rig)
    path = tmp_path / "twin.toml"
    path.write_text("[spread]\nstiffness = 0.0\n")
    assert rispa.MockRig(config=str(path)).config["spread"]["stiffness"] == 0.0
    with pytest.raises(ValueError, match="spread.stiffness = 0.9"):
        rispa.MockRig(config={"spread": {"stiffness": 0.9}})
    with pytest.raises(ValueError, match="unknown field"):
        rispa.MockRig(config={"plant": {"stifness_scale": 1.0}})
    with pytest.raises(ValueError, match="spa_override"):
        rispa.MockRig(spas=2, config={"spa_override": [{"index": 4, "damping_scale": 2.0}]})


def test_identify_recovers_the_twins_gain_and_writes_params(tmp_path):
    rig = rispa.MockRig(seed=2, config={"plant": {"stiffness_scale": 1.4, "damping_scale": 1.3}})
    cal = rispa.calibrate(str(tmp_path / "cal.json"), rig=rig)
    model = rispa.identify([cal.staircase_path], str(tmp_path / "model.toml"))
    assert model.n_spas == 5 and model.path == str(tmp_path / "model.toml")
    gains = [s.static_gain_per_kpa.value for s in model.spas]
    assert abs(np.median(gains) / (0.004 / 1.4) - 1.0) < 0.15
    taus = [s.time_constant_secs.value for s in model.spas]
    assert abs(np.median(taus) / (0.6 * 1.3) - 1.0) < 0.15
    assert {f.name for f in model.fixed} == {"mass_kg", "area_m2"}
    run = rispa.generate_symmetric(0.6, params=model.path)
    assert abs(run.occlusion[-1, 0] - 0.6) < 0.01
    assert model.to_dict()["params"]["spa_override"][0]["index"] == 0


def test_identify_refuses_bad_input(tmp_path):
    traj = str(tmp_path / "t.mcap")
    rispa.generate_symmetric(0.6).write(traj)
    with pytest.raises(ValueError, match="no /rispa/sensors"):
        rispa.identify([traj])
    with pytest.raises(ValueError, match="a list of paths"):
        rispa.identify(traj)
    with pytest.raises(ValueError, match="command"):
        rispa.identify([traj], input="pressure")
    with pytest.raises(FileNotFoundError):
        rispa.identify([str(tmp_path / "none.mcap")])


def test_generate_refuses_overlapping_tips_unless_allowed():
    with pytest.raises(ValueError, match="80.3 %"):
        rispa.generate_symmetric(1.0)
    run = rispa.generate_symmetric(0.8, spas=20, allow_overlap=True)
    assert run.occlusion.shape[1] == 20
    rispa.generate_asymmetric([1.0, 0.8, 0.8, 0.8, 0.8])
