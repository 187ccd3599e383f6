"""rispa.plot (matplotlib, Agg backend) and the .plot() methods; skipped without matplotlib."""

import json

import numpy as np
import pytest

matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")

import matplotlib.figure  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402

import rispa  # noqa: E402
import rispa.plot  # noqa: E402


@pytest.fixture(autouse=True)
def close_figures():
    yield
    plt.close("all")


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("plot")
    trajectory = str(d / "sym60.mcap")
    rispa.generate_symmetric(0.6, duration_secs=3).write(trajectory)
    calibration = rispa.calibrate(str(d / "cal.json"), seed=1)
    recording = str(d / "open60.mcap")
    rispa.replay(trajectory, recording, repeats=2, seed=1, calibration=str(d / "cal.json"))
    return trajectory, recording, calibration


def labels(fig):
    return {(ax.get_xlabel(), ax.get_ylabel()) for ax in fig.axes if ax.get_visible() and ax.axison}


def test_a_trajectory_plots_occlusion_and_pressure_per_spa(files):
    trajectory = rispa.generate_symmetric(0.6, duration_secs=3)
    fig = trajectory.plot()
    assert isinstance(fig, matplotlib.figure.Figure)
    assert labels(fig) == {("", "occlusion (%)"), ("time (s)", "pressure (kPa)")}
    top, bottom = fig.axes
    # Five occlusions and five references, five pressures.
    assert len(top.get_lines()) >= 10 and len(bottom.get_lines()) == 5
    final = top.get_lines()[0].get_ydata()[-1]
    assert final == pytest.approx(60.0, abs=1.0)
    from_file = rispa.read(files[0]).plot()
    assert labels(from_file) == labels(fig)


def test_a_recording_plots_one_axes_per_spa_with_its_band(files):
    _, recording, _ = files
    fig = rispa.read(recording).plot(simulation=files[0])
    spa_axes = [ax for ax in fig.axes if ax.axison]
    assert len(spa_axes) == 5
    assert all(ax.get_xlabel() == "time (s)" and ax.get_ylabel() == "occlusion (%)" for ax in spa_axes)
    # The ±std band, and median, truth, reference, simulation lines.
    assert all(len(ax.collections) == 1 and len(ax.get_lines()) == 4 for ax in spa_axes)
    assert rispa.analyze(recording).plot().axes


def test_a_calibration_plots_the_maps_and_the_sensor_fits(files):
    _, _, calibration = files
    fig = calibration.plot()
    assert [ax.get_xlabel() for ax in fig.axes] == ["time (s)", "applied pressure (kPa)", "sensor reading (counts)"]
    assert fig is not None and rispa.plot.calibration(calibration.path).axes


def test_shape_and_design_figures(files, tmp_path):
    fig = rispa.plot.shape(files[0], times_secs=[0.0, 1.0, 3.0])
    ax = fig.axes[0]
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("x (mm)", "y (mm)")
    assert ax.get_aspect() == 1.0
    design = rispa.plot.design(tip_width_mm=[5.8, 8.0])
    steps = [line for line in design.axes[0].get_lines() if line.get_label().startswith("tip width")]
    assert len(steps) == 2
    # Five SPAs of 5.8 mm fit at 80 %, as the paper found.
    x, y = steps[0].get_xdata(), steps[0].get_ydata()
    assert y[np.argmin(np.abs(x - 80.0))] == 5
    path = tmp_path / "design.png"
    design.savefig(path, dpi=50)
    assert path.stat().st_size > 1000


def one_line(excinfo):
    message = str(excinfo.value)
    assert message and "\n" not in message
    return message


def test_bad_input_is_one_clear_error(files, tmp_path):
    with pytest.raises(rispa.InvalidInputError, match="not a calibration") as e:
        rispa.plot.calibration(42)
    one_line(e)
    not_cal = tmp_path / "not-cal.json"
    not_cal.write_text(json.dumps({"format": "something else"}))
    with pytest.raises(rispa.InvalidInputError, match="not a calibration .no points") as e:
        rispa.plot.calibration(not_cal)
    one_line(e)
    garbage = tmp_path / "garbage.json"
    garbage.write_text("{not json")
    with pytest.raises(rispa.InvalidFileError, match="garbage.json: not a calibration JSON file") as e:
        rispa.plot.calibration(garbage)
    one_line(e)
    with pytest.raises(rispa.MissingFileError, match="no such file") as e:
        rispa.plot.calibration(tmp_path / "missing.json")
    one_line(e)
    trajectory = str(tmp_path / "t.mcap")
    rispa.generate_symmetric(0.4, duration_secs=1).write(trajectory)
    with pytest.raises(rispa.InvalidInputError, match="not a rig recording") as e:
        rispa.plot.recording(trajectory)
    one_line(e)
    with pytest.raises(rispa.InvalidInputError, match="int is not a trajectory or recording") as e:
        rispa.plot.trajectory(3)
    one_line(e)
    with pytest.raises(rispa.InvalidInputError, match="simulation: list is not a trajectory") as e:
        rispa.plot.recording(files[1], simulation=[1, 2])
    with pytest.raises(rispa.MissingFileError):
        rispa.plot.trajectory(str(tmp_path / "missing.mcap"))
    assert not plt.get_fignums(), "a failed plot leaves no figure open"
