"""Memory bounded by a constant, not by the run: the CLI's peak RSS at the process boundary.

A replay streams every tick to its recording and keeps only a bounded
summary for its report, so its peak resident set does not grow with the
repeats. Each command runs under a fresh interpreter that reports its
child's peak (``RUSAGE_CHILDREN``'s ``ru_maxrss``). Memory, unlike time, does not
depend on the machine's load, so a ratio between two runs in the same test
is a fair check; the ratio allowed (1.5) is far below what keeping the run
cost (about 5 at the sizes used here).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from support import rispa_cli

pytestmark = pytest.mark.skipif(
    not sys.platform.startswith("linux"), reason="ru_maxrss is in KiB on Linux only"
)

#: The largest peak RSS of N repeats over that of one repeat that passes.
RSS_RATIO_MAX = 1.5


#: Runs argv[1:] and prints its peak RSS (KiB): a fresh, small interpreter, because
#: Linux carries a process's peak across fork and exec, so a child of pytest
#: itself would report pytest's own size.
_MEASURE = (
    "import resource, subprocess, sys; "
    "subprocess.run(sys.argv[1:], check=True, stdout=subprocess.DEVNULL); "
    "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)"
)


def _peak_rss_kib(args: list[str]) -> int:
    """Runs the CLI with `args`, checks it succeeded, and returns its peak RSS (KiB)."""
    measured = subprocess.run(
        [sys.executable, "-S", "-c", _MEASURE, str(rispa_cli()), *args],
        capture_output=True,
        text=True,
    )
    assert measured.returncode == 0, measured.stderr
    return int(measured.stdout)


@pytest.fixture(scope="module")
def trajectory(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("memory") / "step.mcap"
    _peak_rss_kib(["generate", "symmetric", "--occlusion", "0.6", "-o", str(path)])
    return path


def _replay_rss_kib(trajectory: Path, repeats: int) -> int:
    output = trajectory.with_name(f"replay{repeats}.mcap")
    rss_kib = _peak_rss_kib(
        [
            "replay", str(trajectory), "--rig", "mock", "--speed", "max",
            "--rest-secs", "0", "--settle-secs", "0",
            "--repeats", str(repeats), "-o", str(output),
        ]
    )
    output.unlink()
    return rss_kib


def test_a_replays_peak_memory_does_not_grow_with_its_repeats(trajectory: Path) -> None:
    one_kib = _replay_rss_kib(trajectory, 1)
    many_kib = _replay_rss_kib(trajectory, 100)
    assert many_kib < RSS_RATIO_MAX * one_kib, (
        f"peak RSS {many_kib} KiB for 100 repeats, {one_kib} KiB for one"
    )


def test_a_long_generation_has_the_peak_memory_of_a_short_one(tmp_path: Path) -> None:
    def generate_rss_kib(duration_secs: int) -> int:
        output = tmp_path / f"step{duration_secs}.mcap"
        return _peak_rss_kib(
            [
                "generate", "symmetric", "--occlusion", "0.6",
                "--duration-secs", str(duration_secs), "-o", str(output),
            ]
        )

    short_kib = generate_rss_kib(10)
    long_kib = generate_rss_kib(1000)
    assert long_kib < RSS_RATIO_MAX * short_kib, (
        f"peak RSS {long_kib} KiB for 1000 s, {short_kib} KiB for 10 s"
    )
