"""Bad input raises exceptions that subclass ValueError, naming the argument; no panic reaches Python."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import rispa


def raises_value_error(match: str):
    return pytest.raises(ValueError, match=match)


@pytest.mark.parametrize("occlusion", [1.5, -0.1, "abc", float("nan"), "150%", None, [0.5]])
def test_bad_occlusion(occlusion) -> None:
    with pytest.raises(rispa.InvalidInputError, match="occlusion") as info:
        rispa.generate_symmetric(occlusion)
    assert isinstance(info.value, ValueError)
    assert isinstance(info.value, rispa.RispaError)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: rispa.generate_asymmetric([1.0, 0.8, 1.5, 0.8, 0.8]), r"occlusions\[2\]"),
        (lambda: rispa.generate_asymmetric("1.0,abc,0.8,0.8,0.8"), r"occlusions\[1\]"),
        (lambda: rispa.generate_asymmetric([0.8, 0.8], spas=5), "spas"),
        (lambda: rispa.generate_peristaltic(1.5), "amplitude"),
        (lambda: rispa.generate_peristaltic(0.6, baseline=0.8), "baseline"),
        (lambda: rispa.generate_peristaltic(0.6, frequency_cpm=0), "frequency_cpm"),
        (lambda: rispa.generate_peristaltic(0.6, cycles=-1), "cycles"),
        (lambda: rispa.generate_symmetric(0.8, duration_secs=-1), "duration_secs"),
        (lambda: rispa.generate_symmetric(0.8, duration_secs="ten"), "duration_secs"),
        (lambda: rispa.generate_symmetric(0.8, rate_hz=0), "rate_hz"),
        (lambda: rispa.generate_symmetric(0.8, initial_occlusion=1.2), "initial_occlusion"),
        (lambda: rispa.generate_symmetric(0.8, seed=-1), "seed"),
        (lambda: rispa.generate_symmetric(0.05), "valve range"),  # below what the vacuum holds
        (lambda: rispa.generate_custom([0, 1], [[0.5] * 5]), "occlusions"),
        (lambda: rispa.generate_custom([1, 0], [[0.5] * 5, [0.5] * 5]), "time"),
        (lambda: rispa.generate("sideways", 0.8), "kind"),
        (lambda: rispa.max_spas_that_fit(0.8, tip_width_mm=-1), "tip_width_mm"),
        (lambda: rispa.max_spas_that_fit(1.5), "occlusion"),
        (lambda: rispa.Ring().static_occlusion([1.0, 2.0]), "pressure_kpa"),
        (lambda: rispa.Ring().hold_pressure_kpa(1.5), "occlusion"),
    ],
)
def test_bad_scenario_arguments(call, match: str) -> None:
    with pytest.raises(rispa.InvalidInputError, match=match) as info:
        call()
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize("spas", [0, -1, 2.5, "five", True])
def test_bad_spa_count(spas) -> None:
    with raises_value_error("spas"):
        rispa.Ring(spas=spas)
    with raises_value_error("spas"):
        rispa.generate_symmetric(0.8, spas=spas)


@pytest.mark.parametrize(
    ("params", "match"),
    [
        ({"spa": {"mass_kg": float("nan")}}, "mass_kg"),
        ({"spa": {"mass_kg": -0.02}}, "mass_kg"),
        ({"spa_override": [{"index": 1, "stiffness_n_per_m": 0.0}]}, r"spa\[1\]\.stiffness_n_per_m"),
        ({"spa_override": [{"index": 9, "mass_kg": 0.02}]}, "index"),
        ({"valve": {"pressure_min_pa": 2e5}}, "pressure_min_pa"),
        ({"spa": {"mas_kg": 0.02}}, "mas_kg"),
        ({"controller": {"pressure_scale_pa": "big"}}, "params"),
        ({"fabrication_spread": 2.0}, "fabrication_spread"),
        (42, "params"),
    ],
)
def test_bad_params(params, match: str) -> None:
    with raises_value_error(match):
        rispa.Ring(params=params)
    with raises_value_error(match):
        rispa.generate_symmetric(0.8, params=params)


@pytest.mark.parametrize(("text", "match"), [("[spa]\nmass_kg = nan\n", "mass_kg"), ("[spa]\nmass_kg = -1.0\n", "mass_kg"), ("[spa\n", "line 1")])
def test_bad_params_file(tmp_path: Path, text: str, match: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with raises_value_error(match) as info:
        rispa.Ring(params=path)
    assert str(path) in str(info.value)


def test_missing_params_file(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError) as info:
        rispa.Ring(params=tmp_path / "nope.toml")
    assert isinstance(info.value, ValueError)
    assert isinstance(info.value, rispa.MissingFileError)


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((np.ones((2, 3)), np.ones((2, 1)), np.eye(2)), "A"),
        ((np.eye(3), np.ones((2, 1)), np.eye(3)), "B"),
        ((np.eye(3), np.ones((3, 1)), np.eye(2)), "Q"),
        ((np.eye(3), np.ones((3, 2)), np.eye(3), np.eye(3)), "R"),
        ((np.eye(3), np.ones((3, 1)), np.eye(3), np.eye(1), np.ones((2, 1))), "S"),
        ((np.ones((2, 2, 2)), np.ones((2, 1)), np.eye(2)), "A"),
        (([["a", "b"], ["c", "d"]], np.ones((2, 1)), np.eye(2)), "A"),
        ((np.eye(2) * 1j, np.ones((2, 1)), np.eye(2)), "A"),
        ((np.array([[np.nan, 0], [0, 1]]), np.ones((2, 1)), np.eye(2)), "A"),
        ((-np.eye(2), np.ones((2, 1)), np.array([[1.0, 2.0], [0.0, 1.0]])), "Q"),  # not symmetric
        ((-np.eye(2), np.ones((2, 2)), np.eye(2), np.array([[1.0, 2.0], [0.0, 1.0]])), "R"),  # not symmetric
    ],
)
def test_bad_matrices(args, match: str) -> None:
    for solver in (rispa.care, rispa.lqr, rispa.dare, rispa.dlqr):
        if solver in (rispa.care, rispa.dare) and np.iscomplexobj(args[0]):
            continue  # care and dare take complex data (as SciPy does)
        if solver in (rispa.lqr, rispa.dlqr) and match == "S":
            match_here = "N"
        else:
            match_here = match
        with pytest.raises(rispa.InvalidInputError, match=rf"\b{match_here}\b") as info:
            solver(*args)
        assert isinstance(info.value, ValueError)


def test_missing_file_to_read(tmp_path: Path) -> None:
    missing = tmp_path / "missing.mcap"
    with pytest.raises(ValueError) as info:
        rispa.read(missing)
    assert isinstance(info.value, FileNotFoundError)
    assert isinstance(info.value, rispa.MissingFileError)
    assert info.value.filename == str(missing)
    with raises_value_error("missing.mcap"):
        rispa.read(str(missing))


def test_not_a_trajectory_file(tmp_path: Path) -> None:
    path = tmp_path / "notes.mcap"
    path.write_text("these are notes, not MCAP")
    with pytest.raises(rispa.InvalidFileError, match="not") as info:
        rispa.read(path)
    assert isinstance(info.value, ValueError)
    truncated = tmp_path / "cut.mcap"
    whole = rispa.generate_symmetric(0.8, duration_secs=1).write(tmp_path / "whole.mcap")
    truncated.write_bytes(Path(whole).read_bytes()[:200])
    with pytest.raises(rispa.InvalidFileError):
        rispa.read(truncated)


def test_write_into_a_missing_directory_leaves_nothing(tmp_path: Path) -> None:
    run = rispa.generate_symmetric(0.8, duration_secs=1)
    target = tmp_path / "no" / "such" / "dir" / "out.mcap"
    with pytest.raises(ValueError) as info:
        run.write(target)
    assert isinstance(info.value, OSError)
    assert not (tmp_path / "no").exists()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"reference_occlusion": np.full((10, 5), 0.5)}, "reference_occlusion"),
        ({"pressure_kpa": np.zeros((21, 4))}, "pressure_kpa"),
        ({"pressure_kpa": np.full((21, 5), 500.0)}, "pressure_kpa"),
        ({"time_secs": np.zeros(21)}, "time_secs"),
        ({"time_secs": np.arange(21) / 20.0 - 1.0}, "time_secs"),
        ({"occlusion": np.zeros((21, 3))}, "occlusion"),
        ({"reference_occlusion": np.full((21, 5), 1.5)}, "reference_occlusion"),
        ({"clamped": np.zeros((20, 5), dtype=bool)}, "clamped"),
        ({"events": [{"time_secs": 0.0, "kind": "explode"}]}, "kind"),
        ({"params": {"spa": {"mass_kg": -1.0}}}, "mass_kg"),
        ({"metadata": {"start_time_ns": "1"}}, "start_time_ns"),
        ({"start_time_ns": -5}, "start_time_ns"),
    ],
)
def test_bad_arrays_to_write(tmp_path: Path, kwargs: dict, match: str) -> None:
    args = {
        "time_secs": np.arange(21) / 20.0,
        "reference_occlusion": np.full((21, 5), 0.5),
        "pressure_kpa": np.zeros((21, 5)),
    }
    extra = {key: kwargs.pop(key) for key in list(kwargs) if key not in args}
    args.update(kwargs)
    path = tmp_path / "bad.mcap"
    with raises_value_error(match):
        rispa.write_trajectory(path, args["time_secs"], args["reference_occlusion"], args["pressure_kpa"], **extra)
    assert list(tmp_path.iterdir()) == []


def test_write_rejects_other_objects(tmp_path: Path) -> None:
    with raises_value_error("trajectory"):
        rispa.write(tmp_path / "x.mcap", {"time_secs": [0.0]})
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: rispa.generate_symmetric(0.8, integrator="euler"), 'integrator = "euler" is not allowed: give "auto", "exact" or "rk4"'),
        (lambda: rispa.generate_symmetric(0.8, integrator=4), 'integrator: expected "auto", "exact" or "rk4", got int'),
        (lambda: rispa.generate_symmetric(0.8, initial_occlusion=[0.2, 0.3]), "initial_occlusion: expected one value or one per SPA (5), got 2"),
        (lambda: rispa.identify(["x.mcap"], input="torque"), 'input = "torque" is not allowed: give "command" or "feedback"'),
        (lambda: rispa.replay("t.mcap", "r.mcap", repeats=-3), "repeats = -3 is not allowed: give 1 … 10000"),
        (lambda: rispa.replay("t.mcap", "r.mcap", repeats=2**40), f"repeats = {2**40} is not allowed: give 1 … 10000"),
    ],
)
def test_closed_choices_and_bounds_are_named_with_what_is_allowed(call, message: str) -> None:
    """The choices' one table and the library's bounds, in Python's words."""
    with pytest.raises(rispa.InvalidInputError) as info:
        call()
    assert str(info.value) == message


def test_library_messages_name_keyword_arguments_not_flags(tmp_path) -> None:
    """A message about a request field names the keyword (`calibration = …`), never a CLI flag."""
    trajectory = rispa.generate_symmetric(0.6, duration_secs=1).write(tmp_path / "t.mcap")
    with pytest.raises(rispa.InvalidInputError) as info:
        rispa.replay(trajectory, tmp_path / "r.mcap", closed_loop=True)
    text = str(info.value)
    assert "(calibration = cal.json from rispa calibrate)" in text, text
    assert "--" not in text and "`" not in text, text
