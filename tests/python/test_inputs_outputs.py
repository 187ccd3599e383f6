"""Inputs are never outputs, a failed calibration keeps the last good pair, and
no special file blocks a command (issue 26, items 1 to 3).

Each case runs the real ``rispa`` binary (or the Python function) and checks
what a user is promised: a refused run exits 1 with one ``error:`` line that
names both files, and the input is byte for byte what it was; a faulted or
interrupted calibration leaves ``NAME.json`` and ``NAME.staircase.mcap`` as
they were and keeps its own staircase as ``NAME.failed.staircase.mcap``; a
FIFO or a device, as an input or at ``NAME.partial``, is refused at once (every
run has a timeout, so a hang fails instead of hanging the suite).
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import time
from pathlib import Path

import pytest

import rispa
from support import rispa_cli

TIMEOUT_SECS = 60
TARGETS = "time_secs,spa0,spa1\n0,0.2,0.2\n1,0.5,0.4\n"


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(rispa_cli()), *args], capture_output=True, text=True, timeout=TIMEOUT_SECS
    )


def _refused(result: subprocess.CompletedProcess, *names: object) -> str:
    """Exit 1 and one `error:` line naming every one of `names`."""
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == 1, result.stderr
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert "panicked" not in result.stderr
    for name in names:
        assert str(name) in lines[0], (name, lines[0])
    return lines[0]


def _links(target: Path, name: str) -> list[Path]:
    """The target itself, a symbolic link and a hard link to it."""
    soft = target.with_name(f"soft-{name}")
    soft.symlink_to(target)
    hard = target.with_name(f"hard-{name}")
    os.link(target, hard)
    return [target, soft, hard]


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("inputs")
    targets = d / "t.csv"
    targets.write_text(TARGETS)
    params = d / "p.toml"
    params.write_text("[lqr]\n")
    trajectory = d / "traj.mcap"
    rispa.generate_symmetric(0.6, spas=2, duration_secs=1.0).write(trajectory)
    calibration = d / "cal.json"
    result = _run("calibrate", "--rig", "mock", "--spas", "2", "--speed", "max", "-o", str(calibration))
    assert result.returncode == 0, result.stderr
    twin = d / "twin.toml"
    twin.write_text(_run("rig", "template", "mock").stdout)
    return {
        "targets": targets,
        "params": params,
        "trajectory": trajectory,
        "calibration": calibration,
        "staircase": d / "cal.staircase.mcap",
        "twin": twin,
    }


def _generate_cases(f: dict[str, Path]) -> list[tuple[str, Path, list[str]]]:
    return [
        ("targets", f["targets"], ["generate", "custom", "--targets", str(f["targets"])]),
        ("params", f["params"], ["generate", "symmetric", "--occlusion", "0.5", "--params", str(f["params"])]),
        (
            "calibration",
            f["calibration"],
            ["generate", "symmetric", "--occlusion", "0.5", "--spas", "2", "--calibration", str(f["calibration"])],
        ),
    ]


@pytest.mark.parametrize("which", ["targets", "params", "calibration"])
def test_generate_refuses_its_input_as_output_by_path_and_through_links(files, which):
    name, input_path, args = next(c for c in _generate_cases(files) if c[0] == which)
    before = input_path.read_bytes()
    for output in _links(input_path, f"gen-{name}{input_path.suffix}"):
        _refused(_run(*args, "-o", str(output)), output, input_path)
        assert input_path.read_bytes() == before


@pytest.mark.parametrize("which", ["trajectory", "calibration", "twin"])
def test_replay_refuses_its_inputs_as_output(files, which):
    input_path = files[which]
    before = input_path.read_bytes()
    args = ["replay", str(files["trajectory"]), "--rig", "mock", "--spas", "2", "--speed", "max"]
    args += ["--calibration", str(files["calibration"]), "--rig-config", str(files["twin"])]
    for output in _links(input_path, f"replay-{which}{input_path.suffix}"):
        _refused(_run(*args, "-o", str(output)), output, input_path)
        assert input_path.read_bytes() == before


def test_calibrate_refuses_its_rig_configuration_as_output_or_staircase(files, tmp_path):
    twin = files["twin"]
    before = twin.read_bytes()
    for output in _links(twin, "cal-twin.json")[1:]:
        args = ["calibrate", "--rig", "mock", "--spas", "2", "--speed", "max", "--rig-config", str(twin)]
        _refused(_run(*args, "-o", str(output)), output, twin)
    staircase = tmp_path / "c.staircase.mcap"
    staircase.symlink_to(twin)
    line = _refused(
        _run("calibrate", "--rig", "mock", "--speed", "max", "--rig-config", str(twin), "-o", str(tmp_path / "c.json")),
        twin,
    )
    assert "its staircase" in line
    assert twin.read_bytes() == before


def test_identify_refuses_a_recording_as_its_parameter_file(files):
    recording = files["staircase"]
    before = recording.read_bytes()
    for output in _links(recording, "id.toml")[1:]:
        _refused(_run("identify", str(recording), "-o", str(output)), output, recording)
        assert recording.read_bytes() == before


def test_python_gets_the_same_refusals(files, tmp_path):
    trajectory, calibration = files["trajectory"], files["calibration"]
    before = {p: p.read_bytes() for p in (trajectory, calibration, files["staircase"])}
    rig = rispa.MockRig(spas=2)
    for output in _links(trajectory, "py-traj.mcap")[1:]:
        with pytest.raises(rispa.InvalidInputError, match="another name"):
            rispa.replay(trajectory, output, rig=rig, speed="max")
    for output in _links(calibration, "py-cal.mcap")[1:]:
        with pytest.raises(rispa.InvalidInputError, match="the calibration file"):
            rispa.replay(trajectory, output, rig=rig, speed="max", calibration=calibration)
    for output in _links(files["staircase"], "py-id.toml")[1:]:
        with pytest.raises(rispa.InvalidInputError, match="one of the recordings"):
            rispa.identify([files["staircase"]], output)
    assert {p: p.read_bytes() for p in before} == before


def _pair(directory: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(directory.iterdir()) if p.name.startswith("cm.") and "failed" not in p.name}


def test_a_faulted_calibration_over_a_good_one_keeps_the_pair(tmp_path):
    output = tmp_path / "cm.json"
    args = ["calibrate", "--rig", "mock", "--spas", "2", "--speed", "max", "-o", str(output)]
    assert _run(*args).returncode == 0
    pair = _pair(tmp_path)
    assert sorted(pair) == ["cm.json", "cm.staircase.mcap"]
    at_secs = random.randint(1, 60)
    result = _run(*args, "--fault", f"leak:0@{at_secs}")
    assert result.returncode == 3, (at_secs, result.stderr)
    failed = tmp_path / "cm.failed.staircase.mcap"
    assert str(failed) in result.stderr, result.stderr
    assert _pair(tmp_path) == pair, at_secs
    kept = rispa.read(failed)
    assert any("fault" in entry["message"] for entry in kept.log)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cm.failed.staircase.mcap", "cm.json", "cm.staircase.mcap"]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_an_interrupted_calibration_over_a_good_one_keeps_the_pair(tmp_path, sig):
    output = tmp_path / "cm.json"
    assert _run("calibrate", "--rig", "mock", "--spas", "2", "--speed", "max", "-o", str(output)).returncode == 0
    pair = _pair(tmp_path)
    delay_secs = random.uniform(0.2, 1.5)
    process = subprocess.Popen(
        [str(rispa_cli()), "calibrate", "--rig", "mock", "--spas", "2", "-o", str(output)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    running = tmp_path / "cm.running.staircase.mcap.partial"
    deadline = time.monotonic() + 20
    while not running.exists():
        assert time.monotonic() < deadline, "the staircase never started"
        time.sleep(0.01)
    time.sleep(delay_secs)
    process.send_signal(sig)
    _, stderr = process.communicate(timeout=TIMEOUT_SECS)
    assert process.returncode == 128 + sig, (delay_secs, stderr)
    failed = tmp_path / "cm.failed.staircase.mcap"
    assert str(failed) in stderr, stderr
    assert _pair(tmp_path) == pair, delay_secs
    assert any(sig.name in entry["message"] for entry in rispa.read(failed).log)


def test_python_calibrate_faulted_keeps_the_pair(tmp_path):
    output = tmp_path / "cm.json"
    rispa.calibrate(output, rig=rispa.MockRig(spas=2), speed="max")
    pair = _pair(tmp_path)
    with pytest.raises(rispa.RispaError, match="cm.failed.staircase.mcap"):
        rispa.calibrate(output, rig=rispa.MockRig(spas=2, faults=["leak:1@20"]), speed="max")
    assert _pair(tmp_path) == pair
    assert (tmp_path / "cm.failed.staircase.mcap").is_file()


@pytest.fixture
def fifo(tmp_path) -> Path:
    path = tmp_path / "fifo"
    os.mkfifo(path)
    return path


def _special_input_cases(special: Path, f: dict[str, Path], out: Path) -> list[list[str]]:
    s = str(special)
    return [
        ["generate", "custom", "--targets", s, "-o", str(out)],
        ["generate", "symmetric", "--occlusion", "0.5", "--params", s, "-o", str(out)],
        ["generate", "symmetric", "--occlusion", "0.5", "--calibration", s, "-o", str(out)],
        ["replay", s, "--rig", "mock", "--speed", "max", "-o", str(out)],
        ["replay", str(f["trajectory"]), "--rig", "mock", "--spas", "2", "--speed", "max", "--calibration", s, "-o", str(out)],
        ["replay", str(f["trajectory"]), "--rig", "mock", "--spas", "2", "--speed", "max", "--rig-config", s, "-o", str(out)],
        ["calibrate", "--rig", "mock", "--speed", "max", "--rig-config", s, "-o", str(out.with_suffix(".json"))],
        ["identify", s],
        ["info", s],
        ["analyze", s],
        ["rig", "check", "--sim", "--rig-config", s],
    ]


@pytest.mark.parametrize("kind", ["fifo", "device"])
def test_fifos_and_devices_as_inputs_are_refused_at_once(files, tmp_path, fifo, kind):
    special = fifo if kind == "fifo" else Path("/dev/zero")
    said = "a FIFO" if kind == "fifo" else "a character device"
    out = tmp_path / "out.mcap"
    # A command that blocked on the FIFO or read /dev/zero for ever would
    # hit _run's timeout (TIMEOUT_SECS) and fail the test.
    for args in _special_input_cases(special, files, out):
        result = _run(*args)
        line = _refused(result, special)
        assert said in line and "regular file" in line, (args, line)
        assert not out.exists() and not out.with_suffix(".json").exists(), args


@pytest.mark.parametrize("command", ["generate", "replay", "calibrate"])
def test_a_fifo_at_the_temporary_is_refused_at_once(files, tmp_path, command):
    output = {"generate": "p3.mcap", "replay": "p3.mcap", "calibrate": "p3.json"}[command]
    partial = {"calibrate": "p3.staircase.mcap.partial"}.get(command, output + ".partial")
    os.mkfifo(tmp_path / partial)
    args = {
        "generate": ["generate", "symmetric", "--occlusion", "0.5"],
        "replay": ["replay", str(files["trajectory"]), "--rig", "mock", "--spas", "2", "--speed", "max"],
        "calibrate": ["calibrate", "--rig", "mock", "--speed", "max"],
    }[command]
    line = _refused(_run(*args, "-o", str(tmp_path / output)), tmp_path / partial)
    assert "not a regular file" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == [partial]


def test_python_refuses_fifos_at_once(files, fifo):
    with pytest.raises(rispa.RispaError, match="a FIFO"):
        rispa.read(fifo)
    with pytest.raises(rispa.RispaError, match="a FIFO"):
        rispa.replay(fifo, fifo.with_name("r.mcap"), rig=rispa.MockRig(spas=2), speed="max")
    with pytest.raises(rispa.RispaError, match="a FIFO"):
        rispa.generate_symmetric(0.5, params=fifo)
