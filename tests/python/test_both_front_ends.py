"""Every command through both front ends: the same request gives the same
payloads (files message by message, reports key by key) from the CLI and
from Python."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path
from typing import Any

import pytest

import rispa
from support import rispa_cli

#: Keys that say who asked or when, not what was computed.
WHO_AND_WHEN = ("start_time_ns", "interface", "command_line", "timestamp", "frame_id_timestamp")


def cli(*args: str) -> subprocess.CompletedProcess[str]:
    done = subprocess.run([str(rispa_cli()), *args], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return done


def _plain(value: Any) -> Any:
    """`value` without the keys that say who asked or when."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items() if k not in WHO_AND_WHEN}
    if isinstance(value, list):
        return [_plain(v) for v in value]
    return value


def payloads(path: Path) -> dict[str, list[Any]]:
    """Every message per topic, read by the foreign reader, without times."""
    from mcap.reader import make_reader

    with open(path, "rb") as handle:
        messages: dict[str, list[Any]] = {}
        for _, channel, message in make_reader(handle).iter_messages():
            messages.setdefault(channel.topic, []).append(_plain(json.loads(message.data)))
    return messages


def same_files(a: Path, b: Path, topics: tuple[str, ...]) -> None:
    pa, pb = payloads(a), payloads(b)
    for topic in topics:
        assert topic in pa and pa[topic] == pb[topic], topic


TRAJECTORY = ("/rispa/reference", "/rispa/command", "/rispa/state", "/rispa/scene")
RECORDING = ("/rispa/reference", "/rispa/command", "/rispa/sensors", "/rispa/truth")


@pytest.mark.parametrize(
    "flags, call",
    [
        (["asymmetric", "--occlusion", "1,.8,.8,.8"], lambda: rispa.generate_asymmetric([1, 0.8, 0.8, 0.8], duration_secs=2)),
        (["peristaltic", "--amplitude", "0.6", "--cycles", "0.5"], lambda: rispa.generate_peristaltic(0.6, cycles=0.5, duration_secs=2)),
        (["symmetric", "--occlusion", "40%", "--controller", "finite-horizon", "--integrator", "rk4"], lambda: rispa.generate_symmetric("40%", controller="finite-horizon", integrator="rk4", duration_secs=2)),
    ],
    ids=["asymmetric-without-spas", "peristaltic", "finite-horizon-rk4"],
)
def test_generate(tmp_path: Path, flags: list[str], call: Any) -> None:
    cli("generate", *flags, "--duration-secs", "2", "-o", str(tmp_path / "cli.mcap"))
    python = call().write(tmp_path / "python.mcap")
    same_files(tmp_path / "cli.mcap", Path(python), TRAJECTORY)


def test_generate_custom_reads_the_same_targets(tmp_path: Path) -> None:
    targets = tmp_path / "t.csv"
    targets.write_text("time_secs,a,b,c\n0,0.3,0.3,0.3\n1,0.6,0.5,0.4\n2,0.6,0.5,0.4\n")
    cli("generate", "custom", "--targets", str(targets), "-o", str(tmp_path / "cli.mcap"))
    python = rispa.generate_custom(*rispa.read_targets(targets)).write(tmp_path / "python.mcap")
    same_files(tmp_path / "cli.mcap", Path(python), TRAJECTORY)


@pytest.fixture(scope="module")
def rig_files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A calibration, a trajectory and its replay from each front end, on the same mock."""
    d = tmp_path_factory.mktemp("rig")
    cli("calibrate", "--rig", "mock", "--seed", "3", "--speed", "max", "-o", str(d / "cli-cal.json"))
    rispa.calibrate(d / "py-cal.json", seed=3)
    trajectory = rispa.generate_symmetric(0.6, duration_secs=3).write(d / "t.mcap")
    flags = ["--rig", "mock", "--seed", "3", "--speed", "max", "--repeats", "2", "--calibration", str(d / "cli-cal.json")]
    cli("replay", str(trajectory), *flags, "-o", str(d / "cli-run.mcap"))
    rispa.replay(trajectory, d / "py-run.mcap", repeats=2, seed=3, calibration=d / "py-cal.json")
    cli("replay", str(trajectory), *flags, "--closed-loop", "-o", str(d / "cli-closed.mcap"))
    rispa.replay(trajectory, d / "py-closed.mcap", repeats=2, seed=3, calibration=d / "py-cal.json", closed_loop=True)
    return {"dir": d}


def test_calibrate(rig_files: dict[str, Path]) -> None:
    d = rig_files["dir"]
    a, b = (json.loads((d / f"{who}-cal.json").read_text()) for who in ("cli", "py"))
    a["staircase"].pop("recording"), b["staircase"].pop("recording")
    assert a == b
    same_files(d / "cli-cal.staircase.mcap", d / "py-cal.staircase.mcap", ("/rispa/command", "/rispa/sensors", "/rispa/truth"))


@pytest.mark.parametrize("run", ["run", "closed"])
def test_replay_and_analyze(rig_files: dict[str, Path], run: str) -> None:
    d = rig_files["dir"]
    same_files(d / f"cli-{run}.mcap", d / f"py-{run}.mcap", RECORDING)
    table = json.loads(cli("analyze", str(d / f"cli-{run}.mcap"), "--json").stdout)
    python = rispa.analyze(d / f"py-{run}.mcap").to_dict()
    assert Path(table.pop("file")).name == f"cli-{run}.mcap" and Path(python.pop("file")).name == f"py-{run}.mcap"
    assert table == python


def test_identify(rig_files: dict[str, Path]) -> None:
    d = rig_files["dir"]
    report = json.loads(cli("identify", str(d / "cli-cal.staircase.mcap"), "--json").stdout)
    python = rispa.identify([d / "py-cal.staircase.mcap"]).to_dict()
    report.pop("recordings"), python.pop("recordings")
    assert report == python


def test_a_staircase_both_ways_from_each_front_end(tmp_path: Path) -> None:
    # The paper's 5 kPa staircase both ways is 89 steps; 40 kPa steps keep it short.
    cli("calibrate", "--rig", "mock", "--seed", "2", "--speed", "max", "--step-kpa", "40", "--direction", "both", "-o", str(tmp_path / "cli.json"))
    a = json.loads((tmp_path / "cli.json").read_text())
    assert a["staircase"]["direction"] == "both"
    assert [p.get("falling", False) for p in a["points"]] == [False] * 6 + [True] * 5
    assert all(spa["hysteresis_occlusion"] > 0 for spa in a["spas"])
    python = rispa.calibrate(tmp_path / "py.json", seed=2, speed="max", direction="down")
    assert python.staircase.direction == "down" and python.points[0].pressure_kpa == 140.0
    assert all(p.falling for p in python.points)
    for bad in ("sideways", 3):
        with pytest.raises(rispa.InvalidInputError, match="direction"):
            rispa.calibrate(tmp_path / "bad.json", seed=2, speed="max", direction=bad)
    result = subprocess.run(
        [str(rispa_cli()), "calibrate", "--rig", "mock", "--direction", "sideways", "-o", str(tmp_path / "bad.json")],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 2 and "up" in result.stderr and "both" in result.stderr, result.stderr
    assert not (tmp_path / "bad.json").exists()
