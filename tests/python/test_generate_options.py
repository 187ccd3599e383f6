"""GenerateOptions: the options the four generate_* functions share, in one object."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

import rispa

GENERATORS = {
    "generate_symmetric": (0.6,),
    "generate_asymmetric": ([0.6, 0.5, 0.4],),
    "generate_peristaltic": (0.6,),
    "generate_custom": ([0.0, 1.0], [[0.3, 0.3, 0.3], [0.6, 0.5, 0.4]]),
}


def keyword_names(function: object) -> list[str]:
    return [p.name for p in inspect.signature(function).parameters.values() if p.kind is inspect.Parameter.KEYWORD_ONLY]  # type: ignore[arg-type]


def test_the_options_are_the_shared_keywords_of_every_generator() -> None:
    shared = keyword_names(rispa.GenerateOptions)
    assert shared[0] == "spas" and shared[-1] == "calibration" and len(shared) == 13
    for name in GENERATORS:
        keywords = keyword_names(getattr(rispa, name))
        assert keywords[-1] == "options", name
        assert keywords[-1 - len(shared) : -1] == shared, name
    # The class shows the same defaults as the functions.
    options = inspect.signature(rispa.GenerateOptions).parameters
    symmetric = inspect.signature(rispa.generate_symmetric).parameters
    assert all(options[n].default == symmetric[n].default for n in shared)


@pytest.mark.parametrize("name", sorted(GENERATORS))
def test_options_give_what_the_keywords_give(name: str) -> None:
    function = getattr(rispa, name)
    args = GENERATORS[name]
    keywords = dict(spas=3, duration_secs=1.0, rate_hz=40.0, seed=2)
    by_keywords = function(*args, **keywords)
    by_options = function(*args, options=rispa.GenerateOptions(**keywords))
    by_dict = function(*args, options=keywords)
    assert by_keywords.occlusion.shape == (41, 3)
    np.testing.assert_array_equal(by_options.occlusion, by_keywords.occlusion)
    np.testing.assert_array_equal(by_dict.pressure_kpa, by_keywords.pressure_kpa)


def test_a_keyword_replaces_the_option_of_its_name() -> None:
    options = rispa.GenerateOptions(spas=3, duration_secs=1.0)
    run = rispa.generate_symmetric(0.6, options=options, duration_secs=2.0, rate_hz=10.0)
    assert run.occlusion.shape == (21, 3)
    assert rispa.generate_symmetric(0.6, options=options).occlusion.shape == (21, 3)
    # None restores the default.
    assert rispa.generate_symmetric(0.6, options=options, spas=None).n_spas == 5


def test_replace_repr_equality_and_dict() -> None:
    options = rispa.GenerateOptions(spas=4, duration_secs=1.0, controller=None)
    assert repr(options) == "GenerateOptions(spas=4, duration_secs=1.0)"
    assert options.to_dict() == {"spas": 4, "duration_secs": 1.0}
    changed = options.replace(seed=3, spas=None)
    assert changed.to_dict() == {"duration_secs": 1.0, "seed": 3}
    assert options == rispa.GenerateOptions(duration_secs=1.0, spas=4)
    assert options != changed and options != {"spas": 4}
    assert repr(rispa.GenerateOptions()) == "GenerateOptions()"
    # The dict is a copy: changing it changes nothing.
    options.to_dict()["spas"] = 9
    assert options.to_dict()["spas"] == 4


def test_bad_options_are_refused_when_made_in_one_line() -> None:
    with pytest.raises(TypeError, match=r"^GenerateOptions\(\) got an unexpected keyword argument 'spa'; known: spas, ") as info:
        rispa.GenerateOptions(spa=3)
    assert "\n" not in str(info.value)
    with pytest.raises(rispa.InvalidInputError, match="^spas = 0 is not allowed"):
        rispa.GenerateOptions(spas=0)
    with pytest.raises(ValueError, match="^rate_hz: "):
        rispa.GenerateOptions(rate_hz="fast")
    with pytest.raises(ValueError, match='^controller "pid" is not known'):
        rispa.GenerateOptions(controller="pid")
    with pytest.raises(ValueError, match="horizon_secs"):
        rispa.GenerateOptions(controller="lqr", horizon_secs=1.0)
    with pytest.raises(TypeError, match="^allow_overlap: expected a bool, got str$"):
        rispa.GenerateOptions(allow_overlap="yes")
    with pytest.raises(ValueError, match='^integrator = "euler" is not allowed'):
        rispa.GenerateOptions().replace(integrator="euler")
    with pytest.raises(TypeError, match=r"^replace\(\) got an unexpected keyword argument 'seeds'"):
        rispa.GenerateOptions().replace(seeds=1)


def test_bad_options_are_refused_by_the_generators() -> None:
    with pytest.raises(TypeError, match=r"^generate_symmetric\(\) got an unexpected keyword argument 'spa'"):
        rispa.generate_symmetric(0.6, spa=3)
    with pytest.raises(TypeError, match=r"^generate_custom\(\) \(in options\) got an unexpected keyword argument 'spa'"):
        rispa.generate_custom([0.0], [[0.5]], options={"spa": 3})
    with pytest.raises(TypeError, match="^options: expected a GenerateOptions or a dict, got list$"):
        rispa.generate_asymmetric([0.5, 0.5], options=[("spas", 2)])
    with pytest.raises(rispa.InvalidInputError, match="^duration_secs: "):
        rispa.generate_peristaltic(0.6, options=rispa.GenerateOptions(spas=2), duration_secs="long")
    with pytest.raises(TypeError, match="^allow_overlap: "):
        rispa.generate_symmetric(0.6, allow_overlap=1)
    # The scenario's own keywords are not options.
    with pytest.raises(TypeError, match="unexpected keyword argument 'cycles'"):
        rispa.GenerateOptions(cycles=2)


def test_the_from_arrays_keywords_are_checked_too(tmp_path) -> None:
    run = rispa.generate_symmetric(0.6, spas=2, duration_secs=1)
    args = (run.time_secs, run.reference_occlusion, run.pressure_kpa)
    again = rispa.Trajectory.from_arrays(*args, occlusion=run.occlusion, rate_hz=20.0)
    np.testing.assert_array_equal(again.occlusion, run.occlusion)
    with pytest.raises(TypeError, match=r"^rispa\.Trajectory\.from_arrays\(\) got an unexpected keyword argument 'occlusions'"):
        rispa.Trajectory.from_arrays(*args, occlusions=run.occlusion)
    with pytest.raises(TypeError, match=r"^rispa\.write_trajectory\(\) got an unexpected keyword argument 'rate'"):
        rispa.write_trajectory(tmp_path / "t.mcap", *args, rate=20.0)
    assert not (tmp_path / "t.mcap").exists()
