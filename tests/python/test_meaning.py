"""Results keep their meaning, SIGXFSZ is a full disk, one convention for exit codes.

Each case runs the real ``rispa`` binary (and, where there is one, the same
step from Python): a dropped-out SPA stays in the analysis and the summary
says over how many SPAs it is; a recording given twice to identify is
refused; windows, sample times and weights are bounded by the run; a file
size limit (``RLIMIT_FSIZE``, SIGXFSZ at its default action) fails the write
like a full disk; bad flag values exit 2 with one ``error:`` line.
"""

from __future__ import annotations

import json
import random
import resource
import signal
import subprocess
from pathlib import Path

import pytest

import rispa
from support import WRITING_COMMAND_IDS, WRITING_COMMANDS, rispa_cli


def _run(args: list[str], **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([str(rispa_cli()), *args], capture_output=True, text=True, timeout=300, **kwargs)


def _one_error_line(result: subprocess.CompletedProcess) -> str:
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert "panicked" not in result.stderr, result.stderr
    return lines[0]


@pytest.fixture(scope="module")
def dropout(tmp_path_factory) -> Path:
    """A two-repeat replay whose SPA 3 sensor drops out from the start."""
    directory = tmp_path_factory.mktemp("meaning")
    trajectory = directory / "step.mcap"
    rispa.generate_symmetric(0.6, duration_secs=4.0).write(trajectory)
    output = directory / "dropout.mcap"
    args = ["replay", str(trajectory), "--rig", "mock", "--speed", "max", "--repeats", "2"]
    result = _run([*args, "--fault", "sensor-dropout:3@0", "-o", str(output)])
    assert result.returncode == 0, result.stderr
    return output


def test_a_dropped_out_spa_stays_in_the_table_marked_and_out_of_the_summary(dropout):
    text = _run(["analyze", str(dropout)])
    assert text.returncode == 0, text.stderr
    table = text.stdout.splitlines()
    spa_lines = [line.split()[0] for line in table if line.strip()[:1].isdigit()]
    assert spa_lines == ["0", "1", "2", "3", "4"], text.stdout
    (marked,) = [line for line in table if line.split()[:1] == ["3"]]
    assert "DROPPED OUT" in marked, marked
    assert "over 4 of 5 SPAs (SPA 3 dropped out)" in text.stdout, text.stdout
    report = json.loads(_run(["analyze", str(dropout), "--json"]).stdout)
    assert report["dropped_out_spas"] == [3] and report["summary_spas"] == 4
    result = rispa.analyze(dropout)
    assert result.dropped_out_spas == (3,) and result.summary_spas == 4
    assert [row.spa for row in result.rows] == [0, 1, 2, 4]
    assert result.to_dict() == report


def test_identify_refuses_one_recording_given_twice(dropout, tmp_path):
    link = tmp_path / "again.mcap"
    link.symlink_to(dropout)
    for twice in (dropout, link):
        result = _run(["identify", str(dropout), str(twice)])
        assert result.returncode == 1
        assert "give one file twice" in _one_error_line(result)
        with pytest.raises(rispa.InvalidInputError, match="give one file twice"):
            rispa.identify([dropout, twice])


@pytest.mark.parametrize("window", ["1e308", "1e-308", "8"])
def test_the_final_window_is_bounded_by_the_repeat(dropout, window):
    result = _run(["analyze", str(dropout), "--final-window-secs", window])
    assert result.returncode == 1
    line = _one_error_line(result)
    assert f"--final-window-secs {window} is not allowed" in line and "shorter than a repeat's trajectory (4 s)" in line


def test_a_sample_time_before_the_spa_settles_is_refused(tmp_path):
    output = tmp_path / "cal.json"
    result = _run(["calibrate", "--rig", "mock", "--speed", "max", "--sample-at-secs", "1e-308", "-o", str(output)])
    assert result.returncode == 1
    line = _one_error_line(result)
    assert "--sample-at-secs 1e-308 is not allowed: give a time from 2.5 s to under 5 s" in line, line
    assert not output.exists()


def test_the_terminal_weight_is_bounded(tmp_path):
    output = tmp_path / "t.mcap"
    args = ["generate", "symmetric", "--occlusion", "0.5", "--controller", "finite-horizon"]
    result = _run([*args, "--terminal-weight", "1e300", "-o", str(output)])
    assert result.returncode == 2
    assert "--terminal-weight 1e300 is not allowed: a weight from 0 to 1e6" in _one_error_line(result)
    assert _run([*args, "--terminal-weight", "1e6", "-o", str(output)]).returncode == 0


def test_a_repeated_spa_override_is_refused_naming_index_and_line(tmp_path):
    params = tmp_path / "params.toml"
    params.write_text("[[spa_override]]\nindex = 1\nmass_kg = 0.01\n\n[[spa_override]]\nindex = 1\nmass_kg = 0.02\n")
    result = _run(["design", "--params", str(params)])
    assert result.returncode == 1
    line = _one_error_line(result)
    assert "line 5" in line and "index = 1 is given twice (also at line 1)" in line, line
    twin = tmp_path / "twin.toml"
    twin.write_text("[[spa_override]]\nindex = 0\nstiffness_scale = 1.1\n[[spa_override]]\nindex = 0\n")
    output = tmp_path / "cal.json"
    result = _run(["calibrate", "--rig", "mock", "--rig-config", str(twin), "--speed", "max", "-o", str(output)])
    assert result.returncode == 1
    assert "line 4: [[spa_override]] index = 0 is given twice (also at line 1)" in _one_error_line(result)


def _limit_file_size(limit_bytes: int):
    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))
        # SIGXFSZ at its default action (subprocess restores it): the kernel would kill the writer.
        signal.signal(signal.SIGXFSZ, signal.SIG_DFL)

    return limit


@pytest.mark.parametrize("command", WRITING_COMMANDS, ids=WRITING_COMMAND_IDS)
def test_a_file_size_limit_is_a_full_disk_not_a_kill(tmp_path, command):
    trajectory = tmp_path / "step.mcap"
    rispa.generate_symmetric(0.6).write(trajectory)
    work = tmp_path / "out"
    work.mkdir()
    output = work / ("out.json" if command[0] == "calibrate" else "out.mcap")
    args = [str(trajectory) if a == "TRAJECTORY" else a for a in command] + ["-o", str(output)]
    limit_bytes = random.randint(8, 120) * 512
    result = _run(args, preexec_fn=_limit_file_size(limit_bytes))
    assert result.returncode == 1, (limit_bytes, result.returncode, result.stderr)
    line = _one_error_line(result)
    assert "File too large" in line, line
    assert not output.exists(), limit_bytes
    left = sorted(p.name for p in work.iterdir())
    if command[0] == "generate":
        assert left == [], (limit_bytes, left)
        return
    # What was recorded is kept (a temporary named in the error, which recover restores), never as if finished.
    assert len(left) <= 1, (limit_bytes, left)
    for name in left:
        assert name.endswith(".partial") and name in line and "rispa recover" in line, line
        with pytest.raises(rispa.RispaError):
            rispa.read(work / name)
    if command[0] == "replay":
        recorded = [p for p in work.iterdir()]
        if recorded:
            fixed = tmp_path / "fixed.mcap"
            restored = _run(["recover", str(recorded[0]), "-o", str(fixed)])
            if restored.returncode == 0:
                messages = [entry["message"] for entry in rispa.read(fixed).log]
                assert messages, limit_bytes


@pytest.mark.parametrize(
    "args",
    [
        ["layout", "--spas", "0", "-o", "OUT"],
        ["layout", "--spas", "-1", "-o", "OUT"],
        ["replay", "MISSING", "--rig", "mock", "--fault", "leak", "-o", "OUT"],
        ["calibrate", "--rig", "i2c", "-o", "OUT"],
        ["calibrate", "--rig", "i2c-sim", "-o", "OUT"],
        ["design", "--occlusion", "nope"],
        ["layout", "-o", ""],
    ],
)
def test_command_line_mistakes_exit_2_with_one_line(tmp_path, args):
    args = [str(tmp_path / "x") if a == "OUT" else str(tmp_path / "missing.mcap") if a == "MISSING" else a for a in args]
    result = _run(args)
    assert result.returncode == 2, result.stderr
    line = _one_error_line(result)
    assert "allowed are \n" not in result.stderr and not line.endswith("allowed are"), line
    assert "`" not in line, line
