"""Fault injection at the process boundary: signals, a full disk, two writers.

Each case runs the real ``rispa`` binary and checks what a user is promised:
the documented exit code, one line on stderr and no backtrace, no temporary
left, and a file that is either finished and readable or (after SIGKILL)
recoverable with ``rispa recover``. Where valves move, the recording says they
were vented. The moments at which signals arrive are drawn at random on every
run; a failure prints the delay so it can be replayed.
"""

from __future__ import annotations

import os
import random
import signal
import struct
import subprocess
import time
from pathlib import Path

import pytest

import rispa
from support import WRITING_COMMAND_IDS, WRITING_COMMANDS, rispa_cli

EXIT_BY_SIGNAL = {signal.SIGINT: 130, signal.SIGTERM: 143}


def _leftovers(directory: Path) -> list[str]:
    """Temporary names a writer may leave: ``NAME.partial`` or the hashed ``.rispa-*`` names."""
    return sorted(p.name for p in directory.iterdir() if p.name.endswith(".partial") or p.name.startswith(".rispa"))


def _one_line_error(stderr: str) -> None:
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert lines, "no message on stderr"
    assert "panicked" not in stderr and "backtrace" not in stderr.lower(), stderr
    assert all(len(line) < 1000 for line in lines), stderr


def _start(args: list[str], **kwargs) -> subprocess.Popen:
    return subprocess.Popen(
        [str(rispa_cli()), *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kwargs
    )


def _wait_for(path: Path, timeout_secs: float = 20.0) -> None:
    """Waits until `path` exists (the command has started writing)."""
    deadline = time.monotonic() + timeout_secs
    while not path.exists():
        assert time.monotonic() < deadline, f"{path} never appeared"
        time.sleep(0.01)


@pytest.fixture(scope="module")
def trajectory(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("faults") / "step.mcap"
    rispa.generate_symmetric(0.6).write(path)
    return path


def _vented_and_stopped(recording: rispa.Recording, signal_name: str) -> None:
    messages = [entry["message"] for entry in recording.log]
    assert any("vent" in m for m in messages), messages[-5:]
    assert any(signal_name in m for m in messages), messages[-5:]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_during_replay_vents_keeps_the_recording_and_leaves_no_temporary(tmp_path, trajectory, sig):
    output = tmp_path / "run.mcap"
    delay_secs = random.uniform(0.3, 3.0)
    process = _start(["replay", str(trajectory), "--rig", "mock", "--repeats", "2", "-o", str(output)])
    _wait_for(output.with_name(output.name + ".partial"))
    time.sleep(delay_secs)
    process.send_signal(sig)
    _, stderr = process.communicate(timeout=30)
    assert process.returncode == EXIT_BY_SIGNAL[sig], (delay_secs, stderr)
    _one_line_error(stderr)
    assert "vented" in stderr, stderr
    assert _leftovers(tmp_path) == [], delay_secs
    recording = rispa.read(output)
    _vented_and_stopped(recording, sig.name)
    # The rest before the first repeat is recorded, tagged by phase.
    assert "rest" in set(recording.sensors["phase"]), delay_secs
    try:
        analysis = rispa.analyze(output)
    except rispa.InvalidInputError as error:
        # Stopped before the first repeat finished: analyze says so and computes nothing.
        assert "no complete repeat" in str(error), (delay_secs, error)
    else:
        assert analysis.complete_repeats >= 1 and analysis.incomplete_repeats <= 1, delay_secs


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_during_calibration_vents_and_writes_no_calibration(tmp_path, sig):
    output = tmp_path / "cal.json"
    # A staircase that made no calibration is kept under its failed name.
    staircase = tmp_path / "cal.failed.staircase.mcap"
    delay_secs = random.uniform(0.3, 2.0)
    process = _start(["calibrate", "--rig", "mock", "-o", str(output)])
    _wait_for(tmp_path / "cal.running.staircase.mcap.partial")
    time.sleep(delay_secs)
    process.send_signal(sig)
    _, stderr = process.communicate(timeout=30)
    assert process.returncode == EXIT_BY_SIGNAL[sig], (delay_secs, stderr)
    _one_line_error(stderr)
    assert not output.exists(), "a calibration was written from half a staircase"
    assert _leftovers(tmp_path) == [], delay_secs
    _vented_and_stopped(rispa.read(staircase), sig.name)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_during_generate_leaves_no_file(tmp_path, sig):
    output = tmp_path / "big.mcap"
    # 10 000 SPAs take a second or more: long enough to be interrupted.
    process = _start(["generate", "symmetric", "--spas", "10000", "--occlusion", "0.3", "--allow-overlap", "-o", str(output)])
    delay_secs = random.uniform(0.05, 0.5)
    time.sleep(delay_secs)
    process.send_signal(sig)
    _, stderr = process.communicate(timeout=60)
    if process.returncode == 0:
        # It finished first: then the file is whole.
        assert rispa.read(output).n_spas == 10000
    else:
        assert process.returncode == EXIT_BY_SIGNAL[sig], (delay_secs, stderr)
        _one_line_error(stderr)
        assert not output.exists(), delay_secs
    assert _leftovers(tmp_path) == [], delay_secs


def _chunk_spans(data: bytes) -> list[tuple[int, int]]:
    """Offset and size (head included) of each top-level chunk record of a partial."""
    spans, at = [], 8
    while at + 9 <= len(data):
        opcode, length = data[at], struct.unpack_from("<Q", data, at + 1)[0]
        if opcode == 0x06 and at + 9 + length <= len(data):
            spans.append((at, 9 + length))
        at += 9 + length
    return spans


def test_sigkill_during_replay_leaves_a_partial_that_recover_restores(tmp_path, trajectory):
    output = tmp_path / "run.mcap"
    partial = output.with_name(output.name + ".partial")
    delay_secs = random.uniform(2.5, 4.0)
    process = _start(["replay", str(trajectory), "--rig", "mock", "--repeats", "3", "-o", str(output)])
    _wait_for(partial)
    time.sleep(delay_secs)
    process.kill()
    process.communicate(timeout=30)
    assert process.returncode == -signal.SIGKILL
    assert not output.exists() and partial.exists()
    # Reading the cut file says what happened and how to recover it.
    with pytest.raises(rispa.InvalidFileError, match="rispa recover"):
        rispa.read(partial)
    fixed = tmp_path / "fixed.mcap"
    cli = subprocess.run(
        [str(rispa_cli()), "recover", str(partial), "-o", str(fixed), "--json"], capture_output=True, text=True
    )
    assert cli.returncode == 0, cli.stderr
    recording = rispa.read(fixed)
    # Chunks are flushed every second of recording: at most about one second is lost.
    assert recording.duration_secs >= delay_secs - 1.5, (delay_secs, recording.duration_secs)
    assert recording.sensors["counts"].shape[1] == 5
    assert recording.metadata["rispa"]["command"] == "replay"
    # The Python front end restores the same file.
    again = rispa.recover(partial, tmp_path / "again.mcap")
    assert again["messages"] == rispa.recover(partial, tmp_path / "third.mcap")["messages"] > 0
    assert not again["was_complete"]
    # The first two chunks damaged (the only ones holding the channel records
    # as MCAP writes them: the command's before the metadata, the rest
    # after): every later chunk starts with their copies, so only those two
    # chunks' messages are lost.
    data = bytearray(partial.read_bytes())
    for at, size in _chunk_spans(bytes(data))[:2]:
        data[at + size - 10] ^= 0x10
    partial.write_bytes(bytes(data))
    damaged = rispa.recover(partial, tmp_path / "damaged.mcap")
    assert damaged["skipped"] and damaged["dropped_messages"] == 0, damaged
    assert 0 < damaged["messages"] < again["messages"]
    assert rispa.read(tmp_path / "damaged.mcap").sensors["counts"].shape[1] == 5


def test_recover_refuses_what_is_not_a_recording(tmp_path):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    with pytest.raises(rispa.InvalidFileError):
        rispa.recover(junk, tmp_path / "out.mcap")
    with pytest.raises(rispa.MissingFileError):
        rispa.recover(tmp_path / "missing.mcap", tmp_path / "out.mcap")
    cli = subprocess.run([str(rispa_cli()), "recover", str(junk), "-o", str(tmp_path / "out.mcap")], capture_output=True, text=True)
    assert cli.returncode == 1
    _one_line_error(cli.stderr)
    assert not (tmp_path / "out.mcap").exists()
    assert _leftovers(tmp_path) == []


def _with_file_size_limit(limit_blocks: int, args: list[str]) -> subprocess.CompletedProcess:
    """Runs rispa with `ulimit -f` (512-byte blocks): writes past it fail with EFBIG, as on a full disk."""
    script = f"trap '' XFSZ; ulimit -f {limit_blocks}; exec \"$0\" \"$@\""
    return subprocess.run(["sh", "-c", script, str(rispa_cli()), *args], capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("command", WRITING_COMMANDS, ids=WRITING_COMMAND_IDS)
def test_a_full_disk_is_one_line_and_leaves_no_temporary(tmp_path, trajectory, command):
    output = tmp_path / ("out.json" if command[0] == "calibrate" else "out.mcap")
    args = [str(trajectory) if a == "TRAJECTORY" else a for a in command] + ["-o", str(output)]
    limit_blocks = random.randint(8, 120)
    result = _with_file_size_limit(limit_blocks, args)
    assert result.returncode == 1, (limit_blocks, result.stderr)
    _one_line_error(result.stderr)
    assert "File too large" in result.stderr or "No space" in result.stderr, result.stderr
    assert not output.exists(), limit_blocks
    left = _leftovers(tmp_path)
    if command[0] == "generate":
        # A trajectory can be made again: nothing is kept.
        assert left == [], (limit_blocks, left)
        return
    # A rig recording is not thrown away: its temporary is kept, named in the
    # error with the command that restores it, and nothing else is left.
    assert len(left) <= 1, (limit_blocks, left)
    for name in left:
        assert name in result.stderr and "rispa recover" in result.stderr, result.stderr
        fixed = tmp_path / "fixed.mcap"
        restored = subprocess.run(
            [str(rispa_cli()), "recover", str(tmp_path / name), "-o", str(fixed)], capture_output=True, text=True
        )
        if restored.returncode == 0:
            assert rispa.read(fixed).topic_counts, limit_blocks
        else:
            # Cut before its first message: nothing to restore, said in one line.
            _one_line_error(restored.stderr)
            assert not fixed.exists()


def test_two_writers_to_one_path_one_refuses_at_once(tmp_path):
    output = tmp_path / "same.mcap"
    args = ["generate", "symmetric", "--spas", "3000", "--occlusion", "0.3", "--allow-overlap", "-o", str(output)]
    first = _start(args)
    _wait_for(output.with_name(output.name + ".partial"))
    second = subprocess.run([str(rispa_cli()), *args], capture_output=True, text=True, timeout=60)
    first.communicate(timeout=120)
    assert first.returncode == 0
    assert second.returncode == 1, second.stderr
    _one_line_error(second.stderr)
    assert "another" in second.stderr or "locked" in second.stderr, second.stderr
    assert rispa.read(output).n_spas == 3000
    assert _leftovers(tmp_path) == []
